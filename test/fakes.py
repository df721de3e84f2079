"""Stand-ins for the engine's logger and sink in tests without ROS."""


class Log:
    def __init__(self):
        self.errors = []

    def info(self, text):
        pass

    warning = info

    def error(self, text):
        self.errors.append(text)


class Collect:
    """A sink keeping the sample stamps of every message, by topic."""

    def __init__(self):
        self.clocks = []
        self.counts = {}

    def write(self, key, data, ns):
        self.counts[key] = self.counts.get(key, 0) + 1
        if key == 'clock':
            self.clocks.append(ns)

    def ok(self):
        return True
