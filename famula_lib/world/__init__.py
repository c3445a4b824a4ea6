"""Section II, the world: physics (pymunk), its constants, the distance scan, the Gymnasium environment, the reward
signals, reference policies, rendering and the measurements of the clock's properties. Knows no learner."""
