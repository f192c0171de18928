# Health of the simulation bridge (/sim/status), published every `status_period` ticks.
#
# header.stamp: the sim time [s] of the latest tick.
std_msgs/Header header

uint64 tick                        # physics ticks (control periods) stepped since start
string mode                        # "lockstep" or "realtime"
string scenario                    # scenario name

bool watchdog_active               # true while the arms are held because commands stopped
string watchdog_hold               # what holds them: "damping" or "gravity"
uint64 watchdog_engagements        # how many times the watchdog took over

uint64 commands_accepted           # per-arm effort commands taken as they came
uint64 commands_clipped            # accepted after clipping to the effort limits
uint64 commands_rejected           # refused (wrong length, NaN/Inf, unknown arm)

# Real-time mode: wall-clock timing of the ticks since the previous status message.
float64 tick_period_mean_s         # mean wall period between ticks [s]
float64 tick_jitter_max_s          # largest |period - nominal| [s]
uint64 ticks_late                  # ticks that started more than one period late

float64 step_wall_time_mean_s      # mean wall time of one tick's physics [s]

# Sensor-to-command time as the bridge measures it, since the start: from the first message of
# a tick's sensors going out to the bridge taking the command that answers them (tick 0, the
# start-up handshake, not counted). Percentiles to within 2.5 us; 0 while count is 0.
uint64 sensor_to_command_count
float64 sensor_to_command_median_s
float64 sensor_to_command_p99_s
float64 sensor_to_command_max_s
