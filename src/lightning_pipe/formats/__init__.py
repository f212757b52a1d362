"""File formats at the pipeline's edges: ROS 2 MCAP bags, DNG stills, OpenEXR images.

Writers are used by the simulator to produce the raw inputs a real robot would record;
readers are used by ingest. Both sides live here so that the two agree by construction.
"""
