"""What _reproduce.sh's run() left in an output directory, for the reproduction scripts."""
import json
import re


class Runs:
    def __init__(self, out):
        self.out = out

    def sol(self, name):
        """The solution file."""
        with open("%s/%s.json" % (self.out, name)) as f:
            return json.load(f)

    def wall(self, name):
        """The solve's wall time in seconds."""
        with open("%s/%s.wall" % (self.out, name)) as f:
            return float(f.read())

    def verdict(self, name, label="||psi||"):
        """spiral verify's verdict and the anomaly-domain ||psi|| at rtol 1e-13."""
        with open("%s/%s.verify" % (self.out, name)) as f:
            t = f.read()
        m = re.findall(r"rtol 1e-13 \(\d+ steps\): true psi .*\|\|psi\|\| ([0-9.e+-]+)", t)
        return "%s (%s %s)" % ("FEASIBLE" if "  FEASIBLE" in t else "NOT FEASIBLE", label, m[0] if m else "?")
