"""CPGQuad: a CPG-driven quadruped (GhostDog-like) for MuJoCo and Gymnasium."""
