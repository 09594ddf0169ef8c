"""Pictures of gaits: stride snapshots, hand distances and energies, animations, search maps."""

from . import plot as plot
from .animation import animate as animate
from .animation import frame_times as frame_times
from .figures import energy_parts as energy_parts
from .figures import hand_to_hold as hand_to_hold
from .figures import plot_hand_distance as plot_hand_distance
from .figures import plot_search_map as plot_search_map
from .figures import plot_snapshots as plot_snapshots
from .figures import plot_summary as plot_summary
from .figures import snapshot_times as snapshot_times
from .gallery import criteria_lines as criteria_lines
from .gallery import plot_gallery as plot_gallery
from .poses import Segment as Segment
from .poses import pose_at as pose_at
from .poses import segments as segments
