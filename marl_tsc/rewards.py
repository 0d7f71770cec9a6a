"""Reward functions: (previous state, state) -> one reward per agent, shape (n_agents,).

Looked up by name in :data:`REWARDS`; register a new one with :func:`register_reward`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from marl_tsc.state import TrafficState

REWARDS: dict[str, Callable[[TrafficState, TrafficState], np.ndarray]] = {}


def register_reward(
    name: str,
) -> Callable[[Callable[[TrafficState, TrafficState], np.ndarray]], Callable]:
    """Decorator: make a reward function available as ``reward=name``."""

    def add(fn: Callable[[TrafficState, TrafficState], np.ndarray]) -> Callable:
        REWARDS[name] = fn
        return fn

    return add


@register_reward("queue_diff")
def queue_difference(previous: TrafficState, state: TrafficState) -> np.ndarray:
    """Decrease of the total queue: the paper's reward, equation (2).

    ## Reward
    ``R_t = L_t - L_{t+1}``, where ``L`` is the number of halting vehicles (speed <= 0.1 m/s)
    summed over the agent's incoming lanes (equation (1)), read at decision step t and at the
    next decision step. Units: vehicles. Positive when the queue shrank.

    The discounted sum telescopes: the return depends on the action only through a discounted
    sum of future queues scaled by (1 - gamma), which makes greedy choices rest on small
    differences when gamma is close to 1 (0.999 in the paper).

    Returns:
        float32 array of shape (n_agents,).
    """
    return (previous.total_halting - state.total_halting).astype(np.float32)


@register_reward("neg_queue")
def negative_queue(previous: TrafficState, state: TrafficState) -> np.ndarray:
    """Minus the total queue after the action.

    ## Reward
    ``R_t = -L_{t+1}``: minus the halting vehicles on the agent's incoming lanes at the next
    decision step. Units: vehicles. Not telescoping, so the action's effect is not divided by
    (1 - gamma). Not the paper's reward; offered for comparison.

    Returns:
        float32 array of shape (n_agents,).
    """
    del previous
    return (-state.total_halting).astype(np.float32)


@register_reward("neg_queue_squared")
def negative_squared_queue(previous: TrafficState, state: TrafficState) -> np.ndarray:
    """Minus the sum over the agent's lanes of each lane's queue squared.

    ## Reward
    ``R_t = -sum_l q_l(t+1)^2``: ``q_l`` the halting vehicles on lane ``l`` of the agent (its
    incoming lanes, then its upstream lanes with env option ``upstream``) at the next decision
    step. Units: vehicles squared. The quadratic Lyapunov function of max-pressure's stability
    proof (Varaiya 2013): ten vehicles on one lane cost 100, one vehicle on each of ten lanes
    cost 10, so a queue that grows towards the junction upstream (where it blocks other
    movements) costs more than its count. Not the paper's reward.

    Returns:
        float32 array of shape (n_agents,).
    """
    del previous
    return (-np.square(state.halting).sum(axis=1)).astype(np.float32)


@register_reward("neg_wait")
def negative_wait(previous: TrafficState, state: TrafficState) -> np.ndarray:
    """Minus the waiting time on the agent's incoming lanes after the action.

    ## Reward
    ``R_t = -W_{t+1}``: minus the seconds the vehicles on the agent's incoming lanes have been
    waiting (SUMO's lane waiting time, summed over the lanes) at the next decision step. Units:
    seconds. A vehicle's weight grows with its wait, so a starved movement costs more the
    longer it is starved (a queue count weighs every waiting vehicle alike). Close to RESCO's
    ``wait`` reward (which also clips and normalises). Not the paper's reward.

    Returns:
        float32 array of shape (n_agents,).
    """
    del previous
    return (-state.waiting.sum(axis=1)).astype(np.float32)


negative_wait.reads = ("waiting",)


@register_reward("neg_queue_backlog")
def negative_queue_and_backlog(previous: TrafficState, state: TrafficState) -> np.ndarray:
    """Minus the total queue and the insertion backlog after the action.

    ## Reward
    ``R_t = -(L_{t+1} + B_{t+1})``: ``neg_queue``'s halting vehicles on the agent's lanes, plus
    ``B``, the vehicles waiting to be inserted onto the edges of those lanes (no room to enter
    the network there; :attr:`marl_tsc.state.TrafficState.backlog`), at the next decision step.
    Units: vehicles. A full entry lane holds only so many vehicles, so under ``neg_queue`` an
    approach starved at a network entry costs no more the longer it is starved; its backlog
    grows, and the delay metric counts its wait (departure delay). Not the paper's reward.

    Returns:
        float32 array of shape (n_agents,).
    """
    del previous
    return (-(state.total_halting + state.backlog)).astype(np.float32)


negative_queue_and_backlog.reads = ("backlog",)


BACKLOG_CAP = 10.0  # vehicles: the most of an agent's insertion backlog ``neg_queue_capped_backlog`` counts


@register_reward("neg_queue_capped_backlog")
def negative_queue_and_capped_backlog(previous: TrafficState, state: TrafficState) -> np.ndarray:
    """Minus the total queue and the insertion backlog, counted up to :data:`BACKLOG_CAP`.

    ## Reward
    ``R_t = -(L_{t+1} + min(B_{t+1}, 10))``: ``neg_queue_backlog`` with its backlog ``B`` (the
    vehicles waiting to be inserted onto the edges of the agent's lanes) counted up to 10
    vehicles. Units: vehicles. A starved entry still costs more than a full lane, so the agent
    learns to serve it before its backlog builds. Where demand exceeds what the network can
    take, every entry's backlog grows past the cap whatever the agent does; a constant then
    replaces a term that dwarfs the queues and that no action can shrink. Not the paper's reward.

    Returns:
        float32 array of shape (n_agents,).
    """
    del previous
    return (-(state.total_halting + np.minimum(state.backlog, BACKLOG_CAP))).astype(np.float32)


negative_queue_and_capped_backlog.reads = ("backlog",)


SWITCH_COST = 5.0  # vehicles: what ``neg_queue_capped_backlog_switch`` charges per change of green


@register_reward("neg_queue_capped_backlog_switch")
def negative_queue_capped_backlog_and_switch(previous: TrafficState, state: TrafficState) -> np.ndarray:
    """``neg_queue_capped_backlog`` minus a cost for each change of green.

    ## Reward
    ``R_t = -(L_{t+1} + min(B_{t+1}, 10)) - 5 [p_{t+1} != p_t]``: the capped-backlog reward,
    less :data:`SWITCH_COST` (5 vehicles) on the steps in which the agent's green phase
    changed (``p``: :attr:`marl_tsc.state.TrafficState.phase` at the two decision steps). Units:
    vehicles. Each change costs a yellow in which no movement has green; under the queue alone
    a learner pays for that only through the queues it leaves (on arterial4x4 ``city`` changed
    green 206 times per junction-hour, tuned max_wave 51). A light-switch term of this
    kind is part of IntelliLight's reward (Wei et al., KDD 2018). Not the paper's reward.

    Returns:
        float32 array of shape (n_agents,).
    """
    switched = (state.phase != previous.phase).astype(np.float32)
    return (negative_queue_and_capped_backlog(previous, state) - SWITCH_COST * switched).astype(np.float32)


negative_queue_capped_backlog_and_switch.reads = ("backlog",)


@register_reward("pressure")
def negative_pressure(previous: TrafficState, state: TrafficState) -> np.ndarray:
    """Minus the agent's pressure after the action: queue in, minus queue out.

    ## Reward
    ``R_t = -(L_{t+1} - O_{t+1})``: minus the halting vehicles on the agent's incoming lanes
    (and its upstream lanes, env option ``upstream``) plus the halting vehicles on its outgoing
    lanes (the lanes its controlled links lead to), at the next decision step. Units: vehicles.
    RESCO's ``pressure`` reward, except that RESCO subtracts the outgoing lanes only where they
    enter another signalised junction; here every outgoing lane counts, so a queue standing on
    an exit (a full road beyond the light) lowers the pressure too. Maximising it sends vehicles
    where there is room for them, which is what max-pressure does greedily (Varaiya 2013); it
    can be positive.

    Returns:
        float32 array of shape (n_agents,).
    """
    del previous
    if state.outgoing_halting is None:
        raise ValueError("reward 'pressure' needs the state's outgoing_halting (built by the env)")
    return (state.outgoing_halting.sum(axis=1) - state.total_halting).astype(np.float32)


@register_reward("pressure_backlog")
def negative_pressure_and_backlog(previous: TrafficState, state: TrafficState) -> np.ndarray:
    """Minus the agent's pressure and its insertion backlog after the action.

    ## Reward
    ``R_t = -(L_{t+1} + B_{t+1} - O_{t+1})``: ``pressure``'s queue in (``L``) minus queue out
    (``O``), plus ``neg_queue_backlog``'s vehicles waiting to be inserted onto the edges of the
    agent's lanes (``B``), at the next decision step. Units: vehicles. ``pressure`` sees a full
    road beyond the light, ``neg_queue_backlog`` an approach starved at a network entry; this
    reward sees both. Not the paper's reward; it can be positive.

    Returns:
        float32 array of shape (n_agents,).
    """
    return negative_pressure(previous, state) - state.backlog.astype(np.float32)


negative_pressure_and_backlog.reads = ("backlog",)
