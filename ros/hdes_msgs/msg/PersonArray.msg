# The people in one camera frame, nearest first. header.stamp is the frame's time and
# header.frame_id the camera's optical frame, as in the matching sensor_msgs/Image.

std_msgs/Header header
Person[] people
