# One step of the adaptive HOCBF safety filter (paper eq. (18)-(25); docs/decisions.md D4, D9,
# D10, D16), published on /rov/cbf/state by rov_control/cbf_safety_filter.
# header.stamp is the stamp t_k of the sensor sample the step was computed from (the node clock
# for the stale-odometry safe command); header.frame_id is the body frame of the surge force.
# Values that a step did not compute (pass-through modes, the safe command) are NaN.
std_msgs/Header header

# Barrier values: forward eq. (18)-(19) [m], [m/s]; backward eq. (22)-(23) [m], [m/s]
float64 b1f
float64 b2f
float64 b1b
float64 b2b

# Penalty term eq. (21) and its rate Gamma(x, gamma) [m/s^2], [m/s^3]: gamma enters the
# second-order barrier condition beside an acceleration (u_max = m (-B2f/T2 - gamma - ...))
float64 gamma
float64 gamma_rate

# QP bounds after the thrust limits: lower (U_b) and upper (U_f) surge force [N]
float64 u_min
float64 u_max

# Nominal (eq. 17) and filtered (eq. 25) surge force [N]
float64 u_nom
float64 u_safe

# Flags of the step
bool active            # |u_safe - u_nom| > 1e-6 N (docs/metrics.md, the paper's C)
bool bounds_crossed    # U_f and U_b do not intersect (the forward constraint wins)
bool saturated         # a thrust limit binds
bool cbf_infeasible    # the constraint interval lies outside the thrust limits
bool invalid_input     # the filter was handed a non-finite input and used its fallback
bool input_stale       # the filter ran without a current input (nominal timeout, stale odometry)
bool input_fault       # an input was non-finite / rejected and a fallback was used

# Degraded modes of the filter node (docs/nodes.md, the filter as the last line of defence)
bool nominal_late      # the nominal missed the filter's deadline: the held one (or zero) was used
bool estimate_stale    # the estimate missed it: the held one (or the worst-case bound) was used
bool odometry_stale    # no odometry within odometry_timeout_s: the safe command is published
bool input_rejected    # input messages were rejected since the previous publication

# OSQP status value (osqp.SolverStatus; OSQP_UNSOLVED when no QP was solved)
int32 qp_status
# QP solve time [us]
float64 solve_time_us
# Filter formulation: "paper" or "sampled" (control.cbf.formulation)
string formulation

# Safety margins of the sampled-data filter (docs/model_cbf_sampled.md); NaN / false from the
# paper's filter and without a filter step
float64 clearance_m            # hull-to-face clearance at the measured attitude (flat face) [m]
float64 forward_edge_m         # the forward edge x1 is held below (delta_1 or the hull's) [m]
float64 error_bound_n          # the tube's force level, m gamma toward the structure included [N]
float64 operability_margin_m   # room for the vehicle at rest between both conditions [m]
# The odometry plausibility gate (docs/nodes.md, input gate)
float64 gate_jump              # the rejected sample's jump: m, m/s, rad or s by the reason
float64 gate_rejections        # samples the gate rejected since the start
float64 gate_reason            # 0 accepted, else 1 + index in rov_control.input_gate.REASONS:
                               # 1 non_finite, 2 position_jump, 3 velocity_jump,
                               # 4 attitude_jump, 5 not_increasing, 6 duplicate, 7 reacquired
bool operability_alarm         # operability_margin_m below its alarm threshold
bool gate_rejected             # this sample was not believed
bool fallback_active           # the retreat or the hold is commanded (untrusted or stale input)
