# A gesture recognised from the touches, and the command bound to it.

uint8 KIND_TAP=0
uint8 KIND_DOUBLE_TAP=1
uint8 KIND_LONG_PRESS=2
uint8 KIND_TOUCH=3
uint8 KIND_DRAG=4
uint8 KIND_SWIPE=5
uint8 KIND_PINCH=6
uint8 KIND_ROTATE=7
uint8 KIND_PAN=8

std_msgs/Header header  # stamp: the time of the frame that produced it
uint32 frame            # that frame's index in the source
uint16 id               # unique while the gesture lasts
uint8 kind              # KIND_*
string kind_name        # "tap", "double_tap", ... ("" for a kind this version does not know)
uint8 fingers           # fingers in the gesture
uint16 command          # command code bound to the gesture, 0 for none
uint8 sensor
float32 u               # display position of the gesture's centroid, pixels
float32 v
