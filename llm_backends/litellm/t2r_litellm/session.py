"""Write a session file the core ``replay`` backend plays back (``llm.record`` / ``--record FILE``)."""
