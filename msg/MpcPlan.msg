# Diagnostics of one MPC solve: the plan over the horizon and the solver's report.
# Matrices are row-major with the horizon step as rows and rooms as columns: entry
# [k * len(room_names) + i] belongs to step k and room room_names[i].

uint8 STATUS_OPTIMAL = 0
uint8 STATUS_INACCURATE = 1     # solved to reduced accuracy; plan used
uint8 STATUS_FAILED = 2         # solver failed; fallback used
uint8 STATUS_TIME_LIMIT = 3     # time limit hit; fallback used
uint8 STATUS_SKIPPED = 4        # not solved (inputs stale or missing, model mismatch); fallback used

std_msgs/Header header          # stamp: the control sample instant the plan starts at
string[] room_names        # room identifiers; entry i of the arrays below belongs to room i
uint32 horizon                  # N, number of horizon steps
float64 step_s                  # horizon step, s
float64[] predicted_temperature_c  # N x R, temperature at the end of each step, degC
float64[] planned_duty          # N x R, duty cycles, 0..1
float64[] lower_bound_c         # N x R, comfort lower bound, degC
float64[] upper_bound_c         # N x R, comfort upper bound, degC
float64[] slack_k               # N x R, comfort slack epsilon, K
float64 objective               # optimal cost
string model_family             # "armax", "rf", "picnn", "ficnn", "oracle"
string solver                   # "osqp", "slsqp", ...
uint8 status                    # STATUS_*
string status_text              # the solver's own status text
uint32 iterations               # solver iterations
float64 solve_time_s            # wall time of building and solving the problem, s
bool fallback                   # true if the published duty cycles came from the fallback law
string fallback_reason          # why, empty if none
