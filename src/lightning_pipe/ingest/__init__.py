"""Ingest: raw recordings (MCAP bags, DNG stills, MIT EXRs) -> linear tables of the pipeline."""
