"""Planning stages: edges -> assignment (+ fathers) -> timing -> trajectory, tied by pipeline."""
