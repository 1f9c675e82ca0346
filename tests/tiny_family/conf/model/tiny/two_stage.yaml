name: two_stage
family: tiny
encoder: {_target_: tests.tiny_family.models.TinyNet, hidden: 8, lr: 1.0e-2}
ridge: {_target_: tests.tiny_family.models.RidgeStage, alpha: 1.0}
