# Parameters of operator_node, every one at its default (ROS 2 parameter-file format).
#   operator_node --ros-args --params-file config/operator_node.yaml -p lambda:=0.08
# Nested maps are dotted names: -p segmentation.enabled:=false, -p topics.model:=/m.
# A test (operator_node/tests/config.rs) holds this file equal to the built-in defaults.
operator_node:
  ros__parameters:
    # The operator arm's joints, looked up by name in every joint state; the model's
    # dimensions, in this order.
    joints: [left_s0, left_s1, left_e0, left_e1, left_w0, left_w1, left_w2]
    # The model's sampling period (s); joint states are resampled onto it.
    dt: 0.01
    # DP-means distance threshold lambda (rad, Euclidean over the joints) and
    # covariance regulariser gamma (rad^2), Algorithm 1 of the paper. With rest-aware
    # learning (below) lambda only sets how coarse the start and the motion are;
    # 0.2 lets demonstrations of the same goal share their states (docs/compact-models.md,
    # measured on two skills).
    lambda: 0.2
    gamma: 1.0e-4
    # Rest-aware learning (hsmm::rest): each sample is labelled start / motion / rest
    # from the arm's filtered joint speed and only joins states of its own kind, so
    # an end state is the pose the arm rested in, not a blend with the approach.
    # rest.lambda is the finer threshold among rests (the goals): below the ~0.17 rad
    # between the hot-stab receptacles' end poses, above most of the spread of one
    # receptacle's. enabled: false gives Algorithm 1 exactly.
    rest:
      enabled: true
      lambda: 0.14
      enter_speed: 0.03     # rad/s: comes to rest below this ...
      leave_speed: 0.06     # ... leaves rest above this (hysteresis)
      time_constant: 0.05   # s: low-pass filter of the speed (only with window: 0)
      # The joint speed is the least-squares slope over this many seconds (not one
      # difference of two samples, which joint noise of 0.2 mrad at 50 Hz already
      # lifts above enter_speed), and both speed thresholds rise so that
      # enter_speed stays at least noise_multiple times the speed the measured
      # joint noise alone shows (the noise floor is measured online and saved in
      # the model file). window: 0 is the filtered one-step speed of models learned
      # before (a file of before is refused at this default; use fresh). docs/sensors.md.
      window: 0.3
      noise_multiple: 3.0
      # Loops (a valve turned once around ends where the turn began): a sample never
      # rejoins a state its demonstration left, a rest joins only rests of its stage
      # (motions completed before it), no assignment or merge closes a cycle. Needs
      # progress_beta > 0. docs/sensors.md.
      distinct_visits: false
      # Merge two states of one kind whose means come within their threshold
      # (lambda, rest.lambda) and that no transition joins; exact (as if their
      # samples had gone to one state). docs/learner.md.
      merge: true
      # Progress-aware assignment (rad/s; 0: off): a motion sample is assigned on
      # [q, progress_beta * p], p the seconds since the motion began; each state keeps
      # its samples' mean p (the Gaussians stay over q). Demonstrations of one goal
      # then share their motion states (docs/learner.md).
      progress_beta: 0.3
    # Cap on the number of states (the remote refuses larger models); at the cap a
    # sample joins its nearest state, with a warning.
    max_states: 512
    # Where the model is saved (atomically, after every demonstration and on
    # shutdown) and resumed from on start. "~/" is the home directory.
    model_file: "~/.ros/operator_node/model.json"
    # Start from scratch; an existing model file is kept aside as
    # <file>.bad-<time> (unusable) or <file>.prev-<time> (usable).
    fresh: false
    # Seed of the model-id generator; negative: from the operating system.
    seed: -1
    topics:
      joint_states: /robot/joint_states        # sensor_msgs/JointState, in
      recording: /operator/recording           # std_msgs/Bool, in: the recording gate
      goal: /operator/goal                     # std_msgs/Int32, in: the declared goal (-1: none)
      goal_name: /operator/goal_name           # std_msgs/String, in: the goal by name (a new name names the next demonstration's end)
      demonstration: /operator/demonstration   # trajectory_msgs/JointTrajectory, in
      model: /hsmm/model                       # hsmm_msgs/HsmmModel, out, latched
      heartbeat: /teleop/heartbeat             # std_msgs/Header, out
      teleop_command: /teleop/command          # sensor_msgs/JointState, out
      markers: /hsmm/markers                   # visualization_msgs/MarkerArray, out, latched
    # Markers of every published revision for RViz/Foxglove: each state's Gaussian
    # as an ellipsoid of the gripper tip (FK of its mean, J Sigma J^T; 2 sigma),
    # coloured by kind (start blue, motion amber, rest/goal green), its number and
    # mean duration, the transitions as arrows; DELETEALL before a smaller model.
    # frame_id: Baxter's base frame; at most max_states states (the most visited)
    # and 2*max_states arrows. The model's joints must be one arm's 7.
    markers:
      enabled: true
      frame_id: base
      max_states: 64
    # Heartbeats per second (0: none). The heartbeat stops when no joint state
    # was accepted for heartbeat_input_timeout seconds (a blind operator is
    # never reported alive; 0: beat regardless). Its frame_id is
    # "<session>/<revision>;<model_id>" (a session id chosen at start, the newest
    # revision published; docs/sessions.md).
    heartbeat_rate: 20.0
    heartbeat_input_timeout: 0.5
    # Joint states stamped more than max_stamp_skew (s) ahead of the node's
    # clock, or more than max_stamp_age (s) behind it, are dropped and counted
    # (a zero stamp is "no time").
    max_stamp_skew: 2.0
    max_stamp_age: 60.0
    # Largest rate of /teleop/command (Hz); each joint state is forwarded at most
    # once (0: none).
    teleop_rate: 100.0
    # Largest rate of model publications while a demonstration runs (Hz); the model
    # is always published at the end of a demonstration (0: only then).
    model_publish_rate: 2.0
    # Demonstrations delimited by arm motion (until the recording gate is first used
    # in a run). Off unless you choose it here: otherwise ordinary teleoperation
    # would be learned as demonstrations; with it off, demonstrations come from the
    # recording gate, the ~/start_recording and ~/stop_recording services and
    # /operator/demonstration.
    # Joint speed = Euclidean norm of the joint velocities (rad/s) on the dt grid.
    segmentation:
      enabled: false
      start_speed: 0.1      # starts when above this for start_time (s)
      stop_speed: 0.03      # ends when below this (< start_speed) for stop_time (s)
      start_time: 0.1
      stop_time: 0.5
      min_duration: 1.0     # shorter demonstrations are discarded (s)
      pre_roll: 0.3         # seconds before the detection that belong to it
      # The joint speed is the least-squares slope over this window (s; 0: one
      # difference of two grid samples, which 0.2 mrad of joint noise lifts to
      # 0.04 rad/s), and both speeds rise so that stop_speed stays at least
      # noise_multiple times the speed the measured joint noise alone shows.
      window: 0.3
      noise_multiple: 3.0
    # A JointTrajectory with the same stamp and content as one taken within this many
    # seconds is a repeat (ros2 topic pub -t 3) and is ignored.
    trajectory_repeat_window: 10.0
    # Seconds between two warnings about the same kind of bad input.
    warn_interval: 5.0
    # ~/learn_bag (std_srvs/Trigger) learns a recording (ros2 bag record -s mcap) on
    # top of the model, as if its messages had arrived live: name the .mcap file
    # here (ros2 param set /operator_node learn_bag.file /path/demo_0.mcap), then
    # call the service. The topics are those of the recording; empty: the node's
    # own (topics.joint_states, topics.recording, topics.demonstration). A topic
    # the recording does not have is not read (but the joint states must be there).
    learn_bag:
      file: ""
      joint_states_topic: ""
      recording_topic: ""
      demonstration_topic: ""
