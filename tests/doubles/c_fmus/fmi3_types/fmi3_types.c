/* FMI 3.0 CS test double with every scalar type: each input (Float32, Float64, Int8 .. UInt64,
 * Boolean) has an output of its own type, y = u + 1 (Float32: 2 u; Boolean: not u); the String
 * parameter `label` gives n_label = its length (Int32), the Binary parameter `blob` gives
 * blob_sum = the sum of its bytes (UInt64). Memoryless: any step, state get/set. */
#define NV 27
#define VR_TIME 26   /* the independent variable */
enum { U_F32 = 0, U_F64, U_I8, U_U8, U_I16, U_U16, U_I32, U_U32, U_I64, U_U64, U_BOOL,
       Y_F32 = 11, Y_F64, Y_I8, Y_U8, Y_I16, Y_U16, Y_I32, Y_U32, Y_I64, Y_U64, Y_BOOL,
       P_LABEL = 22, P_BLOB, Y_NLABEL, Y_BLOBSUM };
static const char VTYPE[NV] = {'f', 'd', 'b', 'B', 'h', 'H', 'i', 'I', 'q', 'Q', '?',
                               'f', 'd', 'b', 'B', 'h', 'H', 'i', 'I', 'q', 'Q', '?',
                               's', 'y', 'i', 'Q', 'd'};
#define MODEL_STATE
#include "fmi3_cs.inc"

static void model_defaults(Instance *c)
{
    c->r[U_F32] = 0.5; c->r[U_F64] = 1.25;
    c->z[U_I8] = -3; c->z[U_U8] = 200; c->z[U_I16] = -300; c->z[U_U16] = 60000;
    c->z[U_I32] = -70000; c->z[U_U32] = 3000000; c->z[U_I64] = -5; c->z[U_U64] = 7;
    c->z[U_BOOL] = 1;
    strcpy(c->s[P_LABEL], "newt");
    c->y[P_BLOB][0] = 1; c->y[P_BLOB][1] = 2; c->y[P_BLOB][2] = 250;
    c->ylen[P_BLOB] = 3;
}
static int model_init(Instance *c) { (void)c; return 0; }
static void model_outputs(Instance *c)
{
    c->r[VR_TIME] = c->time;
    uint64_t sum = 0;
    c->r[Y_F32] = (double)(2.0f * (float)c->r[U_F32]);
    c->r[Y_F64] = c->r[U_F64] + 1.0;
    c->z[Y_I8] = (int8_t)(c->z[U_I8] + 1);
    c->z[Y_U8] = (uint8_t)(c->z[U_U8] + 1);
    c->z[Y_I16] = (int16_t)(c->z[U_I16] + 1);
    c->z[Y_U16] = (uint16_t)(c->z[U_U16] + 1);
    c->z[Y_I32] = (int32_t)(c->z[U_I32] + 1);
    c->z[Y_U32] = (uint32_t)(c->z[U_U32] + 1);
    c->z[Y_I64] = c->z[U_I64] + 1;
    c->z[Y_U64] = (int64_t)((uint64_t)c->z[U_U64] + 1u);
    c->z[Y_BOOL] = !c->z[U_BOOL];
    c->z[Y_NLABEL] = (int64_t)strlen(c->s[P_LABEL]);
    for (size_t k = 0; k < c->ylen[P_BLOB]; k++) sum += c->y[P_BLOB][k];
    c->z[Y_BLOBSUM] = (int64_t)sum;
}
static fmi3Status model_step(Instance *c, double t, double h, double *reached, int *terminate)
{
    (void)c; (void)terminate;
    *reached = t + h;
    return fmi3OK;
}
