# One person seen by hdes in one camera frame: the fields of a person in `hdes run`'s people.jsonl.
# Camera optical frame: x right, y down, z forward; metres, degrees, seconds, pixels.
# Unknown values (no track yet, not approaching) are NaN; track_id is -1 when the run does not track.

uint32 id                     # rank in this frame: 1 = nearest
int32 track_id                # the same person across frames
float64 distance_m            # the person's distance (median depth, fused with geometry, smoothed over the track)
float64 distance_raw_m        # this frame's distance, before smoothing over the track
string[] distance_sources     # what made distance_raw_m: network, ground_plane, height_prior, floor_scale, track_scale
float64 nearest_m             # a robust nearest point of the person (5th percentile of its depth)
geometry_msgs/Point centroid  # 3D centroid of the person, metres
float64 bearing_deg           # horizontal angle of the centroid from the optical axis, positive to the right
float64 radial_velocity_mps   # rate of change of distance_m; negative = approaching
float64 time_to_contact_s     # distance_m / -radial_velocity_mps while approaching
uint32 track_age_frames       # frames the track has existed
uint32[4] bbox                # x0, y0, x1, y1 (x1 and y1 exclusive), image pixels
uint32 pixels                 # area of the person's mask, image pixels
bool too_close                # nearer than the warning distance, or about to be
