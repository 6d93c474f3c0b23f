/**/talker:
  ros__parameters:
    rate: 50.0
    bad_every: 3
