"""Reinforcement-learning agents (stable-baselines3 PPO and SAC) on ``WindTurbineWake-v0``.

- :mod:`agents.interface`: the agent's observation features and action frame (MBC by default).
- :mod:`agents.sb3`: SB3 VecEnv adapter over the batched vector env, ``make_vec_env``, PPO/SAC factories
  (``agents/hyperparams.yaml``), evaluation callback, checkpoints and exact ``--resume``.
- :mod:`agents.policy`: the ``ppo`` and ``sac`` policies of ``wtw-evaluate`` (``--policy ppo:DIR``).
- ``agents/models/``: shipped models, each with a README giving the command that trained it.

``train.py`` at the repository root is the command line.
"""
