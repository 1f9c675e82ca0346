# Slurm through submitit: each sweep job is one Slurm job (array), submitted from the login node:
#   python train.py -m hydra/launcher=slurm hydra.launcher.partition=gpu experiment=<recipe> model.lr=1e-3,3e-4
# The job runs this repository's .venv python with the submitting shell's environment (sbatch
# exports it: set PYTHONPATH=$PWD first). paths.root must be on shared storage and tracking a server
# (tracking=server tracking.uri=http://<host>:5000), so jobs on different nodes meet.
# Multi-node DDP in one job: nodes=N, tasks_per_node=gpus_per_node=G with trainer=ddp_slurm (one
# Slurm task per GPU; Lightning's SLURMEnvironment reads the ranks from srun).
defaults:
  - submitit_slurm

partition: null          # `sinfo -s` lists them; null = the cluster's default partition
account: null            # charge account, where the cluster asks for one
timeout_min: 240         # wall time of one job (minutes); Slurm stops it after that
nodes: 1                 # nodes per job (DDP across nodes: >1 with trainer=ddp_slurm)
tasks_per_node: 1        # processes per node: 1, or the GPUs per node for DDP
cpus_per_task: 4         # DataLoader workers + the main process
gpus_per_node: 1         # 0 for CPU-only families / baselines
mem_gb: 32               # memory per node (GB)
array_parallelism: 16    # sweep jobs running at once
max_num_timeout: 2       # requeue a job stopped by timeout this many times (a parent run resumes its folds)
additional_parameters: {}   # any other sbatch option, e.g. {mail-type: END, mail-user: me@lab.org}
setup: null              # shell lines run before srun, e.g. ["module load cuda/12.4"]
