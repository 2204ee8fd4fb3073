"""The Gymnasium environments: the scalar env, the compiled vector engine behind the two vector
envs (Gymnasium's and Stable-Baselines3's), the observation box, and the registered ids."""
