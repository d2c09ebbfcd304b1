# remote_node: every parameter with its default.
#   remote_node --ros-args --params-file config/remote_node.yaml -p heartbeat_timeout:=0.3
# (remote_node --print-parameters prints the values in effect in this form.)
remote_node:
  ros__parameters:
    # The teleoperated arm (right | left) and the operator's arm: a model's
    # dimensions and a teleop command's joints must be the operator arm's.
    arm: right
    operator_arm: left
    # Operator-arm values -> remote-arm values: mirror | identity | affine.
    # affine: map_matrix (49 numbers, 7x7 row by row) and map_offset (7).
    map: mirror
    map_matrix: []
    map_offset: []

    # Control ticks per second (Hz); position (command = reference x) or
    # velocity (command = reference xdot).
    control_rate: 100.0
    command_mode: position

    # The arm's command interface: baxter (baxter_core_msgs/JointCommand on
    # topics.joint_command) | forward_position (a ros2_control
    # forward_command_controller: std_msgs/Float64MultiArray on
    # /<controller>/commands) | joint_trajectory (a joint_trajectory_controller:
    # trajectory_msgs/JointTrajectory on /<controller>/joint_trajectory, one point
    # trajectory_time_from_start s ahead). The ros2_control ones need
    # command_mode: position and topics.joint_command set to the controller's
    # topic; joint states then usually come from joint_state_broadcaster
    # (topics.joint_states: /joint_states).
    # joint_names: the robot's names of the arm's 7 joints in the model's order
    # (s0 s1 e0 e1 w0 w1 w2), picked by name from the joint states (any order,
    # other joints ignored) and commanded; [] = Baxter's <arm>_s0 ... <arm>_w2.
    # controller_joints: the controller's `joints` parameter (the order of its
    # command values), each of joint_names once; [] = joint_names' order.
    command_interface: baxter
    joint_names: []
    controller_joints: []
    trajectory_time_from_start: 0.02

    # Link: seconds without a heartbeat (node's monotonic clock) before the link
    # counts as lost; after a loss, seconds of steady heartbeat before teleop
    # resumes; on resume during an autonomous motion: teleop (switch back) or
    # finish (complete the motion first).
    heartbeat_timeout: 0.5
    resume_delay: 0.5
    resume_policy: teleop

    # Teleop: a command older than this (s) is stale - with no heartbeat for as
    # long either (a dead link) the arm makes a protective stop (protective_stop
    # below) and holds where it stopped; with the heartbeat heard it comes to rest
    # on the command's pose. Its velocity is never extrapolated (10 periods
    # of the operator's 100 Hz; a gap of that size on a link with 20 ms jitter
    # and 1 % loss needs 8 losses in a row).
    command_timeout: 0.1

    # Feedback: joint states older than this (s) are not fresh - no motion;
    # an arm farther than this (rad, any joint) from the reference restarts it.
    feedback_max_age: 0.2
    max_tracking_error: 0.3

    # Status messages per second (and one on every mode change).
    status_rate: 10.0

    # Autonomous motion: the end state to finish in (-1: infer the most probable
    # one), stochastic | deterministic generation, the RNG seed, seconds of
    # motion generated, seconds of the arm's own motion the situation is
    # estimated from.
    goal: -1
    generation: stochastic
    seed: 0
    horizon: 60.0
    situation_window: 0.25

    # Goal inference and the confidence gate (docs/goals.md): the goal
    # posterior over goal_window s of the arm's motion, each sample's
    # log-likelihood weighed by goal_evidence_weight (1: every sample an
    # independent observation, which is overconfident); an inferred goal is
    # committed to only at goal_confidence or above, else the arm follows the
    # motion the likely goals share to their branch point and waits there (hold,
    # with the reason in the status). End states whose means put the tip within
    # goal_same_place m of each other are one goal. The operator's intent (its
    # heartbeat) or /remote/goal name the goal instead.
    goal_window: 0.25
    goal_evidence_weight: 0.02
    goal_confidence: 0.99
    goal_same_place: 0.01

    # LQR (eqs. 2-3): R = lqr_r * I, velocity weight lqr_qv; teleop tracks its
    # target like a state of covariance teleop_variance * I (rad^2).
    lqr_r: 1.0
    lqr_qv: 0.0
    teleop_variance: 0.0001

    # Durations: variance floor (steps^2), standard deviation floor as a fraction
    # of the mean, longest stay modelled (s); models with more states are refused.
    min_duration_variance: 1.0
    min_duration_spread: 0.2
    max_stay: 60.0
    max_states: 512

    # Bounded work for any model: models with a dt below min_dt (s), a stay
    # longer than max_stay (s) or duration tables of more than
    # max_duration_cells (K * d_max) are refused; plans are at most
    # max_plan_steps long; one computation on the control loop does at most
    # max_loop_work forward-variable cell updates (window or plan shortened);
    # a preparation longer than max_prepare_time (s) is abandoned.
    min_dt: 0.001
    max_duration_cells: 1000000
    max_plan_steps: 60000
    max_loop_work: 2000000
    max_prepare_time: 10.0

    # Who may speak: the operator session to follow (empty: the first heard;
    # see remote_node/README.md, "Pairing"), seconds the paired session must be
    # silent before another may pair (0: never); joint states and teleop
    # commands stamped more than max_stamp_skew (s) ahead of the node's clock,
    # or more than max_stamp_age (s) behind it, are dropped and counted.
    operator_session: ""
    pairing_timeout: 3.0
    max_stamp_skew: 2.0
    max_stamp_age: 60.0

    # Limits on top of Baxter's position and velocity limits (baxter crate):
    # acceleration (rad/s^2, s0 ... w2), a fraction of the velocity limits, a
    # margin (rad) kept from the position limits.
    acceleration_limits: [2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0]
    velocity_scale: 1.0
    position_margin: 0.0

    # Protective stop on a stale teleop command on a dead link (no heartbeat
    # for command_timeout either; IEC 60204-1 category 2, docs/sessions.md): every joint slows in proportion, the
    # slowest to stop at its deceleration here (rad/s^2, s0 ... w2, each at
    # least its acceleration limit), then the arm holds where it stopped (the
    # stale pose is not tracked). The teleop speed is capped so that such a
    # stop runs the tip on at most tip_distance (m).
    protective_stop:
      deceleration: [8.0, 8.0, 8.0, 8.0, 16.0, 16.0, 16.0]
      tip_distance: 0.02

    # An autonomous motion is finished when, in its last state, the reference is
    # slower than settle_velocity (rad/s) and within settle_position (rad) of the
    # state's mean and of the arm - or after settle_timeout (s) in that state.
    settle_velocity: 0.002
    settle_position: 0.002
    settle_timeout: 10.0

    # The plan's markers (visualization_msgs/MarkerArray on topics.markers, for
    # RViz / Foxglove; docs/markers-and-bags.md): during an autonomous motion
    # (and while waiting at a branch point) the reference path from the
    # situation to the goal as a LINE_STRIP of at most max_path_points tip
    # positions, the current state, the goals with their probabilities; a
    # DELETEALL once the plan is gone. rate: arrays per second; frame_id: the
    # robot's base frame.
    markers:
      enabled: true
      rate: 2.0
      frame_id: base
      max_path_points: 200

    # The model in use kept across a restart: written (atomically) whenever
    # the paired operator's model goes into use, read on start and used as if
    # it had just arrived (until the pairing says whether it is the operator's;
    # remote_node/README.md, "Pairing"), so a restarted remote need not wait
    # for the model to cross the link again. "~/" is the home directory;
    # empty: not kept (e.g. "~/.ros/remote_node/model.json").
    model_file: ""

    topics:
      joint_states: /robot/joint_states
      joint_command: /robot/limb/right/joint_command
      model: /hsmm/model
      heartbeat: /teleop/heartbeat
      teleop_command: /teleop/command
      goal: /remote/goal
      goal_name: /remote/goal_name
      status: /remote/status
      markers: /remote/markers
