# The default profile is params.yaml itself: this overlay changes nothing (`make repro
# PROFILE=default` runs it as a DVC experiment named "default", like any other profile).
