"""Tables and figures of the paper, regenerated from pipeline results."""
