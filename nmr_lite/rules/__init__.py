"""The project's rules on top of a refinement network: the filter's domain and the CAD rules, with one switch."""
