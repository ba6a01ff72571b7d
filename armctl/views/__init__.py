"""What a run or a plan looked like, in the tools people already use: MCAP logs of ROS 2
messages (Foxglove, `ros2 bag`), Rerun recordings with the arm in 3-D, MP4 videos, and plots.

Owns the run sinks beyond the CSV log (`mcap_log.McapLog`, `rerun_recording.RerunRecording`,
`video.StateRecorder`; chosen from the command line by `sinks`), the ROS 2 message definitions
they write (`ros_messages`), the video renderer (`video`), `armctl plot` (`plot`) and the check
that the optional packages are installed (`extras`: the `[viz]` extra). Sits above `control` in
the data flow: it imports `armctl.errors`, `config`, `scene` (the one MuJoCo geometry, placed by
MuJoCo's kinematics) and `control.runlog` (the sink interface, the CSV log); never a backend or
the CLI. `control` never imports it: the CLI passes its sinks to `control.loop.run`.
"""
