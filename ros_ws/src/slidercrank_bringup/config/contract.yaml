# The plant contract in machine-readable form: what slidercrank-conformance checks.
# docs/contract.md is the prose; every clause id below has a section there, and every clause has
# one check registered with @clause("ID") in slidercrank_bringup/conformance/ (tests keep the three
# in step). The suite takes each clause's needs, modes, read_only and tolerances from here only.
#
# Names and QoS are NOT restated here: `name` and `qos` name constants of
# slidercrank_interface.contract_qos, the single source every node uses. Topic and service names are
# relative (they resolve in the driver's namespace) unless they start with '/'.
#
# Per clause:
#   read_only  applicable | not_applicable   a source that takes no commands (a bag replay)
#   modes      the clocks the clause applies to (realtime, lockstep); others report n/a
#   needs      clauses whose failure makes this one untestable (reported "blocked")
#   tolerances numbers the check uses; override one with --set CLAUSE.key=value
version: 1

# Used when the node does not expose the parameter (a read-only source, or a failed IF-PARAMETERS).
defaults:
  rate_hz: 1000.0            # [Hz]
  status_rate_hz: 10.0       # [Hz]
  force_limit: 5.0           # [N]
  command_timeout: 0.1       # [s]
  lockstep_wait_timeout: 2.0 # [s]
  max_speed: 500.0           # [rad/s]

topics:
  joint_states:     {name: TOPIC_JOINT_STATES, type: sensor_msgs/msg/JointState, qos: SENSOR_QOS}
  rod_load:         {name: TOPIC_ROD_LOAD, type: geometry_msgs/msg/WrenchStamped, qos: SENSOR_QOS}
  actuator_command: {name: TOPIC_ACTUATOR_COMMAND, type: slidercrank_msgs/msg/ActuatorCommand, qos: COMMAND_QOS}
  plant_status:     {name: TOPIC_PLANT_STATUS, type: slidercrank_msgs/msg/PlantStatus, qos: STATUS_QOS}
  diagnostics:      {name: TOPIC_DIAGNOSTICS, type: diagnostic_msgs/msg/DiagnosticArray, qos: DIAGNOSTICS_QOS}
  clock:            {name: TOPIC_CLOCK, type: rosgraph_msgs/msg/Clock, qos: CLOCK_QOS}

services:
  reset:       {name: SERVICE_RESET, type: slidercrank_msgs/srv/ResetPlant}
  clear_fault: {name: SERVICE_CLEAR_FAULT, type: slidercrank_msgs/srv/ClearFault}
  # lifecycle services live under the node's fully qualified name (rclpy / rclcpp LifecycleNode)
  change_state: {node_relative: change_state, type: lifecycle_msgs/srv/ChangeState}
  get_state:    {node_relative: get_state, type: lifecycle_msgs/srv/GetState}

# Parameters a driver must declare: name -> ROS parameter type.
parameters:
  required: {force_limit: double, command_timeout: double, rate_hz: double, clock_mode: string,
             status_rate_hz: double}
  optional: {lockstep_wait_timeout: double, max_speed: double, r: double, l: double}

diagnostics:
  # keys every DiagnosticStatus of the driver carries (values as text)
  required_keys: [fault, clock_mode, "applied_force [N]", "force_limit [N]", "command_timeout [s]",
                  "nominal_rate [Hz]", "achieved_rate [Hz]", "period_jitter_p99 [s]",
                  deadline_misses, samples_published, commands_received, commands_rejected,
                  commands_clamped, command_timeouts]

clauses:
  # --- 1 graph interface -----------------------------------------------------------------------
  - id: IF-NODE
    section: "1"
    title: the driver node is on the graph under the given namespace and name
    read_only: not_applicable
  - id: IF-SENSOR-TOPICS
    section: "1"
    title: joint_states (JointState) and rod_load (WrenchStamped) each have one publisher, the driver
  - id: IF-COMMAND-TOPIC
    section: "1"
    title: the driver subscribes to actuator_command (ActuatorCommand)
    read_only: not_applicable
  - id: IF-STATUS-TOPICS
    section: "10"
    title: the driver publishes plant_status (PlantStatus) and /diagnostics (DiagnosticArray)
    read_only: not_applicable
  - id: IF-CLOCK
    section: "5"
    title: lockstep publishes /clock (rosgraph_msgs/Clock); realtime does not
    read_only: not_applicable
  - id: IF-SERVICES
    section: "7"
    title: reset, clear_fault and the lifecycle services change_state / get_state are served
    read_only: not_applicable
  - id: IF-PARAMETERS
    section: "9"
    title: force_limit, command_timeout, rate_hz, status_rate_hz, clock_mode are declared
    read_only: not_applicable

  # --- 3 QoS (offered, read from the graph) ----------------------------------------------------
  - id: QOS-JOINT-STATES
    section: "3"
    title: joint_states offered reliable, volatile (SENSOR_QOS)
    needs: [IF-SENSOR-TOPICS]
  - id: QOS-ROD-LOAD
    section: "3"
    title: rod_load offered reliable, volatile (SENSOR_QOS)
    needs: [IF-SENSOR-TOPICS]
  - id: QOS-COMMAND
    section: "3"
    title: the actuator_command subscription is reliable, volatile (COMMAND_QOS)
    read_only: not_applicable
    needs: [IF-COMMAND-TOPIC]
  - id: QOS-STATUS
    section: "3"
    title: plant_status reliable transient-local (STATUS_QOS); /diagnostics reliable volatile
    read_only: not_applicable
    needs: [IF-STATUS-TOPICS]

  # --- 2 messages, units, conventions (over the observation window) ----------------------------
  - id: DATA-LAYOUT
    section: "2"
    title: joints crank_joint, piston_joint with position/velocity/effort each; rod load in frame piston_pin
    needs: [IF-SENSOR-TOPICS]
    tolerances: {min_samples: 100}
  - id: DATA-RANGE
    section: "2"
    title: values finite and in range (|x_p| <= r, |theta_dot| <= max_speed, |effort| <= force_limit, crank effort 0)
    needs: [DATA-LAYOUT]
    tolerances: {x_p_margin_m: 1.0e-3, rod_load_max_n: 1000.0}
  - id: DATA-KINEMATICS-POSITION
    section: "2"
    title: x_p = r cos(theta) + sqrt(l^2 - r^2 sin^2(theta)) - l within the sensor tolerance
    needs: [DATA-LAYOUT]
    tolerances: {abs_m: 1.0e-4}
  - id: DATA-KINEMATICS-VELOCITY
    section: "2"
    title: v_p = (dx_p/dtheta) theta_dot within the sensor tolerance
    needs: [DATA-LAYOUT]
    tolerances: {abs_m_s: 1.0e-3, rel: 1.0e-3}

  - id: ENC-CONSISTENCY
    section: "2"
    title: theta, theta_dot, x_p, v_p agree in sign and rate (finite differences, kinematics), over motion
    needs: [DATA-LAYOUT]
    # span of the finite differences (quantised encoders need a few samples); factor within rate_rel
    tolerances: {difference_span_s: 0.01, min_motion_rad: 0.02, rate_rel: 0.1}
  - id: ROD-LOAD-SENSOR
    section: "2"
    title: the rod load varies with the motion and opposes the piston's acceleration at its oscillation ends
    needs: [DATA-LAYOUT, DATA-RANGE]  # a piston in mm has no acceleration scale
    tolerances: {min_variation_n: 0.02, min_excursion_m: 5.0e-4, min_accel_m_s2: 0.5,
                 min_turning_points: 3, agree_fraction: 0.8}

  # --- 5 stamps ----------------------------------------------------------------------------------
  - id: STAMP-PAIRED
    section: "5"
    title: every sample's JointState and WrenchStamped carry one stamp
    needs: [DATA-LAYOUT]
  - id: STAMP-MONOTONIC
    section: "5"
    title: stamps strictly increasing on each sensor topic
    needs: [DATA-LAYOUT]
  - id: STAMP-PERIOD
    section: "5"
    title: consecutive stamps 1/rate_hz apart, no sample missing
    needs: [DATA-LAYOUT]
    tolerances: {realtime_abs_s: 5.0e-5, lockstep_abs_s: 0.0}
  - id: STAMP-CLOCK
    section: "5"
    title: "realtime: stamps are wall-clock sample instants; lockstep: simulated time from 0 on /clock"
    needs: [DATA-LAYOUT]
    # spread: the send delay may vary by at most this fraction of command_timeout
    tolerances: {latency_max_s: 0.1, offset_spread_fraction_of_timeout: 0.5}

  # --- 4 timing (publication instants: the DDS source timestamps) -------------------------------
  - id: TIME-RATE
    section: "4"
    title: samples published at rate_hz (realtime; lockstep is paced by the answering node)
    modes: [realtime]
    needs: [DATA-LAYOUT]
    tolerances: {rel: 0.02}
  - id: TIME-JITTER
    section: "4"
    title: publication period jitter |dt - 1/rate_hz| within p99 and max bounds
    modes: [realtime]
    needs: [DATA-LAYOUT]
    # max: a longer gap in the samples starves the controller near the command timeout
    tolerances: {p99_s: 0.01, max_fraction_of_timeout: 0.5}

  # --- 10 status --------------------------------------------------------------------------------
  - id: STATUS-PLANT
    section: "10"
    title: plant_status at status_rate_hz, consistent with the parameters, counters monotonic
    read_only: not_applicable
    needs: [IF-STATUS-TOPICS]
    tolerances: {period_rel: 0.25}
  - id: STATUS-DIAGNOSTICS
    section: "10"
    title: /diagnostics names the node, carries the required keys, level OK while active without fault
    read_only: not_applicable
    needs: [IF-STATUS-TOPICS]

  # --- 6 commands -------------------------------------------------------------------------------
  - id: CMD-RESPONSE
    section: "6"
    title: a force command is applied (JointState piston effort) within the response latency
    read_only: not_applicable
    needs: [IF-COMMAND-TOPIC, DATA-LAYOUT]
    tolerances: {force_abs_n: 1.0e-6, realtime_latency_s: 0.02, lockstep_latency_samples: 1,
                 hold_samples: 50, fraction_of_limit: 0.4}
  - id: ACT-DIRECTION
    section: "6"
    title: a force pulse moves the piston along the force (+x towards TDC) and the crank as the kinematics say
    read_only: not_applicable
    needs: [IF-COMMAND-TOPIC, DATA-RANGE]   # (a piston in mm moves 1000 x: no rest, no scale)
    # pulses of +-fraction_of_limit * force_limit for pulse_s each, free_s of free motion after
    # each, each from near rest (|v_p| <= rest_v_p_m_s, waited for at most settle_s, after a
    # reset to rest where the driver accepts one); free_s 0.5: the emulator swings through ~5
    # turning points in it, and a rig damped faster gains nothing from a longer one
    tolerances: {fraction_of_limit: 0.4, pulse_s: 0.05, free_s: 0.5, settle_s: 3.0,
                 rest_v_p_m_s: 0.03, min_displacement_m: 5.0e-4}
  - id: CMD-HOLD
    section: "6"
    title: zero-order hold, the force is held between commands (one command per 10 samples)
    modes: [realtime]
    read_only: not_applicable
    needs: [CMD-RESPONSE]
    tolerances: {every: 10, samples: 100}
  - id: CMD-CLAMP
    section: "6"
    title: commands beyond force_limit are clamped to +-force_limit and counted
    read_only: not_applicable
    needs: [CMD-RESPONSE]
    tolerances: {samples: 40}
  - id: CMD-NONFINITE
    section: "6"
    title: NaN and +-inf commands are rejected and counted, the held force stays
    read_only: not_applicable
    needs: [CMD-RESPONSE]
    tolerances: {samples: 40}
  - id: CMD-STALE
    section: "6"
    title: commands answering a future sample or one older than command_timeout are rejected
    read_only: not_applicable
    needs: [CMD-RESPONSE]
    tolerances: {commands: 5, samples: 40}
  - id: CMD-WATCHDOG
    section: "6"
    title: "commands stopped -> 0 N and a latched COMMAND_TIMEOUT fault within the timeout"
    read_only: not_applicable
    needs: [CMD-RESPONSE]
    tolerances: {realtime_margin_s: 0.03, lockstep_margin_s: 1.0, lockstep_early_s: 0.2}
  - id: CMD-WATCHDOG-FRESH
    section: "6"
    title: only valid commands feed the watchdog (rejected ones alone -> timeout after command_timeout)
    read_only: not_applicable
    needs: [CMD-RESPONSE]
    tolerances: {realtime_margin_s: 0.03, lockstep_margin_samples: 3}
  - id: FAULT-LATCHED
    section: "6"
    title: while a fault is latched commands are ignored (0 N), status and /diagnostics report it
    read_only: not_applicable
    needs: [CMD-RESPONSE]   # and the fault CMD-WATCHDOG latched (blocked without one)
    tolerances: {samples: 150}
  - id: SRV-CLEAR-FAULT
    section: "7"
    title: clear_fault clears the latched fault and actuation resumes; with none latched it says so
    read_only: not_applicable
    needs: [CMD-RESPONSE, IF-SERVICES]   # and the fault CMD-WATCHDOG latched (blocked without one)
  - id: SRV-RESET
    section: "7"
    title: reset puts the mechanism at (theta0, theta_dot0); a non-finite request is refused
    read_only: not_applicable
    needs: [IF-SERVICES, DATA-LAYOUT]
    tolerances: {theta_abs_rad: 0.02, theta_dot_abs_rad_s: 0.5, samples: 20}

  # --- 8 lifecycle ------------------------------------------------------------------------------
  - id: LC-STATE
    section: "8"
    title: get_state reports active while samples flow and commands are applied
    read_only: not_applicable
    needs: [IF-SERVICES]
  - id: LC-INACTIVE
    section: "8"
    title: "deactivate -> inactive: states still published, commands ignored (0 N)"
    read_only: not_applicable
    needs: [LC-STATE, CMD-RESPONSE]
    tolerances: {samples: 60}
  - id: LC-ACTIVE
    section: "8"
    title: "activate -> active: commands applied again"
    read_only: not_applicable
    needs: [LC-INACTIVE]

  # --- 12 the closed loop (--closed-loop S; on by default in realtime) ---------------------------
  - id: LOOP-CLOSED
    section: "12"
    title: the project's controller and recorder run against the driver without fault, loss or trip
    read_only: not_applicable
    needs: [CMD-RESPONSE, CMD-WATCHDOG]
    # deadline_miss_fraction: a sample sent more than one period late is a miss (section 4); the
    # emulator itself, in the main job on a quiet machine, missed 1.5-8.1 % (5 runs of 40 000
    # samples, docs/contract.md); what would fault the main job (a trip, a fault) is judged as such.
    # machine_lag_p99_s: the suite's own answers later than this at p99 (quiet: ~1 ms) mean the
    # machine holds 1 kHz for no Python process: the driver's misses are then "blocked by the
    # machine", not failed; a trip after the controller itself fell silent (or answered samples
    # older) for command_timeout - CMD-WATCHDOG's margin is the controller's, blocked too
    tolerances: {rate_rel: 0.02, deadline_miss_fraction: 0.1, machine_lag_p99_s: 0.02}
