# Hyperparameters of agents/sb3.py, keyed by env id and algorithm. Everything except `policy` and
# `normalize` is passed to the SB3 constructor; `policy_kwargs.activation_fn` names a torch.nn class.
# `normalize` configures VecNormalize (observations for both, rewards for PPO only).
WindTurbineWake-v0:
  ppo:
    policy: MlpPolicy
    n_steps: 256            # per sub-env and iteration (x n_envs transitions)
    batch_size: 512
    n_epochs: 5
    learning_rate: 3.0e-4
    gamma: 0.98             # horizon ~50 steps = 1.25 s: the pitch actuator and 1P dynamics are fast
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    policy_kwargs:
      net_arch: {pi: [64, 64], vf: [64, 64]}
      activation_fn: Tanh
      log_std_init: -1.0    # std 0.37 of the action range: less pitch noise at the start
    normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  sac:
    policy: MlpPolicy
    learning_rate: 3.0e-4
    buffer_size: 300000
    batch_size: 256
    learning_starts: 5000
    gamma: 0.98
    tau: 0.005
    train_freq: 1           # one vector step (n_envs transitions) ...
    gradient_steps: 2       # ... then this many gradient steps
    ent_coef: auto
    policy_kwargs:
      net_arch: [64, 64]
    normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
