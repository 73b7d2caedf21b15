"""From depth and person masks to people: instances, distances, bearings, warnings; the run pipeline."""
