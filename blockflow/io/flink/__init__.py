"""The fLink FPGA: its register map and device access (`device`), its blocks (`blocks`)."""
