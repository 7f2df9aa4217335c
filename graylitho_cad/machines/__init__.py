"""Machine profiles (what a lithography machine takes) and exposure fields (frames of a design
larger than the machine's frame)."""
