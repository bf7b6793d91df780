# How much worse than the baseline a metric may get before `compare --baseline` fails
# (exit 5): more than abs + rel * |baseline|. The runs are deterministic (--no-timing), so
# these only absorb floating-point differences between machines and compilers.
success_rate: {abs: 0.0}
convergence_time_s_mean: {abs: 0.05, rel: 0.02}
settling_time_s_mean: {abs: 0.05, rel: 0.02}
rmse_error_mean: {abs: 0.002, rel: 0.02}
rmse_joint_mean: {abs: 0.002, rel: 0.02}
state_violations_mean: {abs: 0.5, rel: 0.1}
tag_out_of_view_frames_mean: {abs: 0.5, rel: 0.1}
