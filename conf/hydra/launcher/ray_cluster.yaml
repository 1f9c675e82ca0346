# Hydra's Ray launcher against a running Ray cluster: each sweep job is one Ray task (1 CPU).
# Start the cluster once (its workers import this repository, so start it from the repo root):
#   PYTHONPATH=$PWD ray start --head --port=6379 --num-cpus=<cores>     # + `ray start --address=<head>:6379` per extra node
#   RAY_ADDRESS=<head>:6379 python train.py -m hydra/launcher=ray_cluster experiment=<recipe> model.lr=1e-3,3e-4
# Without RAY_ADDRESS the driver joins a cluster running on this machine ("auto"). Ray >= 2.5x asks
# for the cluster's token: `ray get-auth-token --generate` once, then the same ~/.ray/auth_token (or
# RAY_AUTH_TOKEN) on every node and on the machine that launches the sweep. Every node needs
# this repository at the same path and the same .venv; paths.root must be shared storage (or
# tracking=server) for the jobs' files and runs to meet.
defaults:
  - ray

ray:
  init:
    address: ${oc.env:RAY_ADDRESS,auto}
    # the cluster's own object store (`ray start --object-store-memory`); the launcher's 75 MB default
    # is only allowed when it starts a cluster itself
    object_store_memory: null
  remote:
    num_cpus: 1          # CPUs a job reserves; add num_gpus: 1 for a GPU per job
