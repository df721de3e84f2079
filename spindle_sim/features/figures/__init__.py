"""The paper-figure analogues (``figures``), ``fig22`` and ``campbell``."""
