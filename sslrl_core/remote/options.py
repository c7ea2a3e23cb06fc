"""The remote-local split's settings (ROS parameters of the actor and the remote learner, ``sslrl up ...
--split remote-local``; the same names on both hosts, each side reads its own)."""

from __future__ import annotations

from dataclasses import dataclass

from sslrl_core.settings import check_settings, setting


@dataclass(frozen=True)
class SplitOptions:
    policy_period_s: float = setting(2.0, help="remote-local: the learner sends the actor network's weights at most "
                                               "this often (about 6 MB each at float16 for sac-aug-100 at 100 px)",
                                     unit="s", low=0, low_open=True, flag=None)
    policy_dtype: str = setting("float16", help="remote-local: the weights' type on the link (the actor computes "
                                                "in float32 either way)", choices=("float16", "float32"), flag=None)
    outbox_steps: int = setting(1000, help="remote-local: items the actor keeps unacknowledged before it waits "
                                           "(between steps, the arm still) for the learner host", unit="items",
                                low=1, flag=None)
    resend_s: float = setting(1.0, help="remote-local: the actor sends unacknowledged items again when no "
                                        "acknowledgement came for this long", unit="s", low=0, low_open=True,
                              flag=None)

    def __post_init__(self) -> None:
        check_settings(self, "split option")
