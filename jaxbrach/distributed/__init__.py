"""The jax.distributed runtime: joining a cluster, liveness and failures, results to process 0."""
