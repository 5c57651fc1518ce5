"""The run loop: a batch of seeds stepping their FMU systems in lockstep under a policy.

``run`` composes the parts: the ``interaction`` (one step of the batch, shared with the
Gymnasium episode) over the ``seed_batch`` of ``connected_system``s (the FMUs of one
seed, coupled) and the ``scenario`` that acts from outside (hidden context, sensor
noise); the policy that chooses actions; the ``recorder`` that writes the step log and
the summary, and the observers (``run_observer``: ``snapshots``, ``controller_files``,
``reservoir_space_file``) that store the policy's state at named moments.
"""
