"""The Hokuyo URG-04LX: the SCIP 2.0 codec (`scip`) and its driver (`driver`)."""
