# One touch event of a frame, as omnisurf's tracker reports it.

uint8 PHASE_START=0   # the touch passed its dwell time
uint8 PHASE_MOVE=1    # a touch that is down was seen again (or coasted)
uint8 PHASE_END=2     # the touch left the surface
uint8 PHASE_CANCEL=3  # the source was lost while the touch was down

uint16 id             # unique while the touch is down
uint8 phase           # PHASE_*
uint8 sensor          # which sensor saw it
float32 u             # display position, pixels of the display buffer
float32 v
float32 x_mm          # surface-frame position, mm
float32 y_mm
float32 height_mm     # fingertip height above the surface, mm
