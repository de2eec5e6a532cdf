"""Ring-aware variant of PyElastica 1.0's self-contact kernel (used by pe_ring.py)."""

import numpy as np
from elastica.contact_utils import _dot_product, _find_min_dist, _norm
from numba import njit


@njit(cache=True)
def _ring_self_contact(x, radius, length, tangent, velocity, ext_f, k, nu):
    """RodSelfContact's force law (elastica._contact_functions._calculate_contact_forces_self_rod),
    with the neighbour exclusion taken around the ring (index gap mod n) and all n elements."""
    n = x.shape[1]
    for i in range(n):
        skip = int(1 + np.ceil(0.8 * np.pi * radius[i] / length[i]))
        for j in range(i):
            gap = i - j
            if gap <= skip or n - gap <= skip:
                continue
            ip, jp = (i + 1) % n, (j + 1) % n
            radii_sum = radius[i] + radius[j]
            length_sum = length[i] + length[j]
            del_x = x[:, i] - x[:, j]
            if _norm(del_x) >= radii_sum + length_sum:
                continue
            ei = length[i] * tangent[:, i]
            ej = length[j] * tangent[:, j]
            dv, _, _ = _find_min_dist(x[:, i], ei, x[:, j], ej)
            dlen = _norm(dv)
            dv = dv / dlen
            gamma = radii_sum - dlen
            if gamma < -1e-5:
                continue
            mask = 1.0 if gamma > 0.0 else 0.0
            vrel = 0.5 * ((velocity[:, i] + velocity[:, ip]) - (velocity[:, j] + velocity[:, jp]))
            fmag = 0.5 * mask * (nu * _dot_product(vrel, dv) + k * gamma)
            for c in range(3):
                f = fmag * dv[c]
                ext_f[c, i] -= f
                ext_f[c, ip] -= f
                ext_f[c, j] += f
                ext_f[c, jp] += f


@njit(cache=True)
def _ring_ramp_contact(x, ext_f, K, dc, exclude, ds, dl):
    """filvtk's 'ramp' law (filvtk/effects/contact.py) on the nodes of the ring, for the
    diagnostic run only: node pairs with periodic index gap > exclude and distance d < dc
    repel centrally with force per length g_i = sum_j (K/ds)(dc - d) n_ij ds; the node
    force is g_i * dl.  (filvtk also filters the force spectrally; not done here.)"""
    n = x.shape[1]
    for i in range(n):
        for j in range(i):
            gap = i - j
            if gap <= exclude or n - gap <= exclude:
                continue
            d0 = x[0, i] - x[0, j]
            d1 = x[1, i] - x[1, j]
            d2 = x[2, i] - x[2, j]
            dd = d0 * d0 + d1 * d1 + d2 * d2
            if dd >= dc * dc:
                continue
            d = np.sqrt(dd)
            f = K * (dc - d) * dl / d  # (K/ds)(dc-d) * ds * dl, divided by d for n_ij
            ext_f[0, i] += f * d0
            ext_f[1, i] += f * d1
            ext_f[2, i] += f * d2
            ext_f[0, j] -= f * d0
            ext_f[1, j] -= f * d1
            ext_f[2, j] -= f * d2
