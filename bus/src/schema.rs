//! ROS 2 message definitions (ros2msg) and CDR encoding of the message types: written by the recorder engineer.
