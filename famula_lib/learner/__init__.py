"""Sections III-IV, the learner: its config, the Fig. 3 network, replay, exploration, the paper's equations, a
reference Double DQN to read (one run, autograd) and the batched one to train (R runs, the same maths made fast), and
the lock-step trainer. Knows no clock: it sees environments through Gymnasium's API and their ``info``."""
