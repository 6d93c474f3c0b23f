# Parameters of the transport demo (neck_bringup demo_talker / demo_listener).
/**/talker:
  ros__parameters:
    rate: 20.0            # [Hz]
    segment_count: 258    # segments per message, as in de Bruijn et al. 2016
    message_count: 0      # 0: publish until stopped
    bad_every: 0          # every n-th message invalid (0: off)
/**/listener:
  ros__parameters:
    segment_count: 258
