"""``analyze`` / ``compare`` of recorded and measured files, ``bearing-frequencies``."""
