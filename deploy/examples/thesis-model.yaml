# armpc ARMarkov model (docs/configuration.md: model file)
# y(k) = - sum_{j=1..n} A_j y(k-mu-j+1) + sum_{j=0..mu-1} H_j u(k-j) + sum_{j=1..n} B_j u(k-mu-j+1)
# Each block is a list of rows.
format: armpc-model-1
description: "exact ARMarkov form (mu = 10, n = 3) of the thesis plant (8.78) 1/((s+1)(3s+1)(5s+1)), ZOH at Ts = 1"
sample_time: 1
ny: 1
nu: 1
mu: 10
n: 3
input_names: ["heater"]
output_names: ["temperature"]
markov:  # H_0 .. H_{mu-1}, each ny x nu
  - [[0]]
  - [[0.007676915275902214]]
  - [[0.03584454828148044]]
  - [[0.06294753273854696]]
  - [[0.08018209673704635]]
  - [[0.08785351631589516]]
  - [[0.08845802168579243]]
  - [[0.08449479909703302]]
  - [[0.0779117835578205]]
  - [[0.07007723822020744]]
ar:  # A_1 .. A_n, each ny x ny
  - [[-1.4548616052044874]]
  - [[1.5251524472245905]]
  - [[-0.3641842667881706]]
input:  # B_1 .. B_n, each ny x nu
  - [[0.06189159801595759]]
  - [[0.04274459291274834]]
  - [[0.006023932393497599]]
