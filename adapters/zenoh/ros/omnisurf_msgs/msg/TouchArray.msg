# The touch events of one camera frame (published only for frames that have any).

std_msgs/Header header  # stamp: the frame's time; frame_id: the surface frame
uint32 frame            # the frame's index in the source
uint16 fingers          # touches down after this frame
Touch[] touches
