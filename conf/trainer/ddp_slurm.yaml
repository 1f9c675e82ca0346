# DDP over the tasks of a Slurm job (srun starts one process per task, i.e. per GPU):
#   sbatch --nodes=2 --ntasks-per-node=4 --gpus-per-node=4 --wrap "srun python train.py trainer=ddp_slurm ..."
#   or python train.py -m hydra/launcher=slurm hydra.launcher.nodes=2 hydra.launcher.tasks_per_node=4 \
#        hydra.launcher.gpus_per_node=4 trainer=ddp_slurm ...
# Lightning detects Slurm (SLURMEnvironment: SLURM_PROCID, SLURM_LOCALID, SLURM_NTASKS, the node list)
# and checks that devices = --ntasks-per-node and num_nodes = --nodes, which are read from Slurm here.
defaults:
  - cpu
accelerator: auto
strategy: ddp
devices: ${oc.decode:${oc.env:SLURM_NTASKS_PER_NODE,1}}
num_nodes: ${oc.decode:${oc.env:SLURM_NNODES,1}}
deterministic: false
