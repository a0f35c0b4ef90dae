"""A small module trained for real in seconds: for tests of the mechanics, not of skill."""
from modpilot.training.train import TrainConfig, train


def tiny_module(folder, mission: str = "track", env_steps: int = 400):
    cfg = TrainConfig(run_dir=str(folder), missions=[mission], env_steps=env_steps, net_arch=[32, 32],
                      learning_starts=100, batch_size=64, buffer_size=2_000, checkpoint_every=10_000)
    return train(cfg, command="test", progress_bar=False)
