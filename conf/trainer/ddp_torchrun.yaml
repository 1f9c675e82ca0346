# DDP over processes started by torchrun (one per device, on one or several nodes):
#   torchrun --nnodes=1 --nproc_per_node=2 train.py trainer=ddp_torchrun ...
#   torchrun --nnodes=2 --nproc_per_node=4 --node_rank=<0|1> --master_addr=<node 0> --master_port=29500 train.py trainer=ddp_torchrun ...
# Lightning detects torchrun (TorchElasticEnvironment: RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR from
# its environment) and must be told the same shape: devices = processes per node, num_nodes = nodes.
defaults:
  - cpu
accelerator: auto
strategy: ddp
devices: ${oc.decode:${oc.env:LOCAL_WORLD_SIZE,1}}     # torchrun's --nproc_per_node
num_nodes: ${oc.decode:${oc.env:GROUP_WORLD_SIZE,1}}   # torchrun's --nnodes
deterministic: false
