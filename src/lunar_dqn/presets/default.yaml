# Ours: 8 envs, LayerNorm and dueling 64/64, double DQN, Huber loss, 2-step returns; it stops once landed (a confirmed 200), within a cap of 200k env steps.
# Its values are the defaults of lunar_dqn.config.Config (one place for each default), so this
# file changes nothing. `lunar-dqn config show --preset default` prints them all. Since issue 44
# it is the fast regime (tune_envs' trial 18, docs/tuning.md) made reliable: evaluated on an
# average of the weights (eval_average 0.002, tune_steady's 12-of-12), ε falling over 16k env
# steps whatever the cap (epsilon_steps), and training that stops at the first periodic
# evaluation >= 200 that 100 other fresh episodes confirm at 220 or more (stop_when_solved,
# confirm_margin 20: a 100-episode mean's standard error is about 10); the confirmed weights are
# the ones saved and tested. The search and its held-out check: docs/tuning.md.
{}
