"""Skills: the subtask sequence and its parameters, the search by touch, and running a skill
on any backend (``seam.backend.Backend``)."""
