# One person seen by hdes in one camera frame.
# Same fields as a person in `hdes run`'s people.jsonl. Camera optical frame: x right, y down,
# z forward; metres, degrees, pixels.

uint32 id                     # rank in this frame: 1 = nearest
int32 track_id                # the same person across frames; -1 when the run does not track
float64 distance_m            # median depth of the person's pixels
float64 nearest_m             # 5th percentile of the person's depth: a robust nearest point
geometry_msgs/Point centroid  # 3D centroid of the person's pixels, metres
float64 bearing_deg           # horizontal angle of the centroid from the optical axis, positive to the right
uint32[4] bbox                # x0, y0, x1, y1 (x1 and y1 exclusive), pixels
uint32 pixels                 # mask pixels
bool too_close                # nearer than the run's warning distance
float64 time_to_contact_s     # seconds until the person reaches the camera at the current speed; NaN when unknown
