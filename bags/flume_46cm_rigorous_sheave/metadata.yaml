rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    tow.method: rigorous_sheave
    tow.scenario: flume_46cm
  duration:
    nanoseconds: 33177767586
  files:
  - duration:
      nanoseconds: 33177767586
    message_count: 27465
    path: flume_46cm_rigorous_sheave.mcap
    starting_time:
      nanoseconds_since_epoch: 1797287059464169622
  message_count: 27465
  relative_file_paths:
  - flume_46cm_rigorous_sheave.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1797287059464169622
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 3000
    topic_metadata:
      name: /clock
      offered_qos_profiles: []
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  - message_count: 3001
    topic_metadata:
      name: /ship/imu
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
      type_description_hash: 
        RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
  - message_count: 3001
    topic_metadata:
      name: /ship/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 3001
    topic_metadata:
      name: /sheave/displacement
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 3001
    topic_metadata:
      name: /sheave/velocity
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 3000
    topic_metadata:
      name: /tow/angle
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 3001
    topic_metadata:
      name: /winch/setpoint
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 3001
    topic_metadata:
      name: /winch/state
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 3000
    topic_metadata:
      name: /towfish/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 300
    topic_metadata:
      name: /tow/cable
      offered_qos_profiles: []
      serialization_format: cdr
      type: visualization_msgs/msg/Marker
      type_description_hash: 
        RIHS01_45b13ccf791f225962bf74e746f9644518855d783a6f42ba0cc14fde2b4f3ce0
  - message_count: 159
    topic_metadata:
      name: /diagnostics
      offered_qos_profiles: []
      serialization_format: cdr
      type: diagnostic_msgs/msg/DiagnosticArray
      type_description_hash: 
        RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e
  version: 9
