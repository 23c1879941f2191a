# Fast: an alias of default since issue 44, when the fast regime (8 envs, a small dueling network)
# became the default; kept so that older commands still run.
# Until then it was the default with tune_envs' trial 18 (8 envs, 64/64 LayerNorm dueling, 2-step
# returns, lr 2.83e-3, target 1,250, ε over 16% of the budget); the default now has all of that,
# with averaged evaluation weights, ε over 16k env steps and a stop once landed (docs/tuning.md).
{}
