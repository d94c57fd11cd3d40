/* Compiled kernel of the likelihood-field measurement model (localization/_native).
 *
 * Pure C over flat buffers (Python buffer protocol, no NumPy headers), as
 * nav/_native.c. Its pure NumPy twin is LikelihoodField._weights_numpy in
 * localization/field.py; tests compare the two.
 *
 *   lf_weights(table f32[Hp*Wp], Hp, Wp, ox f32[N], oy f32[N], c f32[N], s f32[N],
 *              bx f32[B], by f32[B], out f64[N])
 *       For each particle i: out[i] = 1 + sum_b table[iy * Wp + ix] with
 *           X = (c_i bx_b - s_i by_b) + ox_i,   Y = (s_i bx_b + c_i by_b) + oy_i
 *       (float32, in this order, no fused multiply-add: the same rounding as the
 *       NumPy twin), ix = trunc(clip(X, 0, Wp - 1)), iy = trunc(clip(Y, 0, Hp - 1)).
 *       (ox, oy) is the sensor origin and (bx, by) the beam end in the sensor frame,
 *       both in cells, offset by +1 into a table padded with one ring of the off-map
 *       value and stored bottom row first, so clipping replaces a bounds test and
 *       truncation equals floor. A NaN coordinate reads the border (off the map).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

static PyObject *py_lf_weights(PyObject *self, PyObject *args)
{
    Py_buffer tab, box, boy, bc, bs, bbx, bby, bout;
    int Hp, Wp;
    if (!PyArg_ParseTuple(args, "y*iiy*y*y*y*y*y*w*", &tab, &Hp, &Wp, &box, &boy, &bc, &bs,
                          &bbx, &bby, &bout))
        return NULL;
    const Py_ssize_t N = box.len / (Py_ssize_t)sizeof(float);
    const Py_ssize_t B = bbx.len / (Py_ssize_t)sizeof(float);
    int bad = Hp < 1 || Wp < 1 || tab.len < (Py_ssize_t)sizeof(float) * Hp * Wp
              || boy.len != box.len || bc.len != box.len || bs.len != box.len
              || bby.len != bbx.len || bout.len < (Py_ssize_t)sizeof(double) * N;
    if (!bad) {
        const float *T = (const float *)tab.buf;
        const float *OX = (const float *)box.buf, *OY = (const float *)boy.buf;
        const float *C = (const float *)bc.buf, *S = (const float *)bs.buf;
        const float *BX = (const float *)bbx.buf, *BY = (const float *)bby.buf;
        double *OUT = (double *)bout.buf;
        const float xmax = (float)(Wp - 1), ymax = (float)(Hp - 1);
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < N; i++) {
            const float c = C[i], s = S[i], ox = OX[i], oy = OY[i];
            double acc = 0.0;
            for (Py_ssize_t b = 0; b < B; b++) {
                float X = c * BX[b];
                float t = s * BY[b];
                X = X - t;
                X = X + ox;
                float Y = s * BX[b];
                t = c * BY[b];
                Y = Y + t;
                Y = Y + oy;
                X = X > 0.0f ? (X < xmax ? X : xmax) : 0.0f;
                Y = Y > 0.0f ? (Y < ymax ? Y : ymax) : 0.0f;
                acc += (double)T[(Py_ssize_t)(int)Y * Wp + (int)X];
            }
            OUT[i] = 1.0 + acc;
        }
        Py_END_ALLOW_THREADS
    }
    PyBuffer_Release(&tab); PyBuffer_Release(&box); PyBuffer_Release(&boy);
    PyBuffer_Release(&bc); PyBuffer_Release(&bs); PyBuffer_Release(&bbx);
    PyBuffer_Release(&bby); PyBuffer_Release(&bout);
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "lf_weights: buffer sizes do not match");
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"lf_weights", py_lf_weights, METH_VARARGS,
     "lf_weights(table, Hp, Wp, ox, oy, c, s, bx, by, out): likelihood-field weights"},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_native", "Compiled likelihood-field kernel.", -1, methods
};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&module); }
