# Closed loop on the twin (copacc.cli.closed_loop; copacc.evaluate.closed_loop): the shared-control trip re-run
_target_: copacc.evaluate.closed_loop.ClosedLoopConfig
_convert_: all
baselines: [mlp]         # end-to-end models driving the ACC besides `model` (the MLP: best end-to-end override MSE, docs/results.md)
trip: null               # the twin trip to re-run (null: the first shared-control trip)
n_folds: 3               # cross-fitting: an overtake is driven by models fitted without its event
assist_time_gap_s: 0.8   # also run every controller with the overtaking assist (only collision avoidance inside this gap, s; ISO 15622 minimum 0.8 s) and the assist alone; null: not
duration_neighbours: 7   # k of the duration model (the profiles are in normalised time; the ACC needs seconds)
n_boot: 1000             # bootstrap resamples of the intervals over overtakes
level: 0.95
