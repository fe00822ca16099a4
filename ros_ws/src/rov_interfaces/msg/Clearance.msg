# Where the vehicle is relative to the safe band and to the structure, from the plant's true state:
# published by rov_sim/simulator on /sim/clearance with every sample it publishes (control samples
# in lockstep, physics steps in realtime), for displays and the record (rov_sim.run_health,
# docs/nodes.md). A real vehicle has no such topic: its clearance is a sensor's business.
# header.stamp is the sample's stamp; header.frame_id is map_ned (x1 is its North axis).
std_msgs/Header header

# Surge position of the body origin, x1 = N [m], and the safe band [delta_2, delta_1] [m]
float64 x1_m
float64 delta_1_m
float64 delta_2_m

# Smallest horizontal distance from the hull box (full attitude) to the pile's surface [m]
# (rov_msgs_py.structure.clearance_m); <= 0 is a contact
float64 clearance_m
# x1_m + clearance_m: the structure's face seen along x1 [m] (a plot draws it beside the band)
float64 face_x1_m

# The run so far: smallest clearance [m]; fraction of samples inside the band since the first
# entry [1] (NaN before it); samples counted
float64 min_clearance_m
float64 in_band_fraction
uint32 samples

bool in_band     # delta_2_m <= x1_m <= delta_1_m
bool contact     # clearance_m <= 0
