# armpc ARMarkov model (docs/configuration.md: model file)
# y(k) = - sum_{j=1..n} A_j y(k-mu-j+1) + sum_{j=0..mu-1} H_j u(k-j) + sum_{j=1..n} B_j u(k-mu-j+1)
# Each block is a list of rows.
format: armpc-model-1
description: "identified by armpc identify from thesis-11-31-prbs.csv: ARMarkov least squares, mu = 10, n = 3, detrend mean, 2100 training samples"
sample_time: 1
ny: 1
nu: 1
mu: 10
n: 3
input_names: ["u1"]
output_names: ["y1"]
markov:  # H_0 .. H_{mu-1}, each ny x nu
  - [[0]]
  - [[-0.0002733397123930981]]
  - [[-0.0003679004294799098]]
  - [[0.008038620844729859]]
  - [[0.036485948269076196]]
  - [[0.060956135474434535]]
  - [[0.08213472188512276]]
  - [[0.08879423550545129]]
  - [[0.08801724245294716]]
  - [[0.08438144643414605]]
ar:  # A_1 .. A_n, each ny x ny
  - [[-1.9015518853820426]]
  - [[2.2129792676026727]]
  - [[-0.6256763045746903]]
input:  # B_1 .. B_n, each ny x nu
  - [[0.07759394158823327]]
  - [[0.07042007576298737]]
  - [[0.08110008583172772]]
