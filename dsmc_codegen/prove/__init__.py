"""Stage five: build (cffi), proof vectors, verification against the kind's reference,
and the same proof on simulated processors (``pil``, ``on_target``)."""
