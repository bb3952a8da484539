// GNG kernel: node memory in LANES banks, a fused sweep (apply pending moves, kills, renormalising shifts
// and error adds; nearest-two search and arg-max error), node write/read, clear.
// Node n lives in bank n % LANES, row n / LANES. Cycle counts are in docs/accelerator.md.
// The lanes move nothing: one fix-up unit takes the nodes a sweep moves (the marked neighbours and the
// pending winner, at most DEG_MAX + 1) one a cycle through the coordinate memories' second port (one L:1
// select, a broadcast write with a per-lane enable), moves them with the rates, keys them against the
// sample and merges its top two into the lanes' (whose keys for those nodes are neutral).
// Errors against a lazy gain (hw/gng_spec.toml GAIN_*): a node stores e' = E * H, H (`gain`, Q2.30, in
// [1, 4)) shared by all, so the decay is H *= INV_DECAY, one shared product, and no lane multiplies: a
// decay sweep that finds H >= 2 at its start halves H and shifts every e' right by one as it writes the
// row back, and H * INV_DECAY follows in the background (ready long before the sweep's result).
// A search's result (res_win) is there with a one-cycle res_ready, a cycle before its done. Its square
// root runs on in the background (the distance sum, dsum) and the winner's error += root becomes a
// pending add of floor(root * H), H of the search (after its sweep's decay step), applied by a later
// sweep's stage C when it reads the winner's row: the first non-search sweep, else the second search
// sweep after it; shifted by the renormalisations since its search (nr, the applying sweep's included),
// after the row's own shift, so the error is NeuPy's whichever sweep applies it. A sweep that applies an
// add whose value is not ready yet waits (S_RWAIT), and a result waits while the root unit is busy with
// the last one (S_HOLD), both counted in the loop's working cycles (`tick`). At most two adds are pending.
// A sweep may start in the done state of a search (the loop's early start with the result strobe), or
// from a search's release itself (auto_ok: H < 2, so it shifts nothing; its decay step follows a cycle
// later from the released result, which is its pending winner and whose add it sees). Such a sweep's row
// 0 is read by the drain: with the release (row0_go) or, when the release is known a cycle ahead, a cycle
// before it (pre_go; dropped if the finish turns into a replay after all).
// Early start (gng_loop_core): moves pushed with mark_late go to the fix-up unit alone (the lanes read
// their old positions; the unit starts late enough that its write-backs land after the last row read),
// kills pushed with mark_late go to a late list that the running sweep does not apply. A stale late move
// in the lanes' own pair voids the result: a replay (at the finish, or after the hold below). A search's result waits while `hold` is high (the last sample's update still running)
// or late kills exist (S_HOLD); then the late list becomes the mark list, and if the winner or second is
// one of them the result is void and a replay pass searches again applying only those kills (no moves,
// no decay, no adds: the first pass applied them); otherwise they stay for the next sweep.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_kernel #(
    parameter LANES = 16,           // distance lanes (banks): a power of two, 1..64
    parameter N_MAX = `GNG_N_MAX    // node slots: a power of two, LANES..2**MARK_ENTRY_BITS
) (
    input  wire                          clk,
    input  wire                          rst,
    input  wire                          start,
    input  wire [31:0]                   cmd,
    /* verilator lint_off UNUSEDSIGNAL */
    input  wire [31:0]                   arg0,   // only the fields of the spec are used
    input  wire [31:0]                   arg1,
    input  wire [31:0]                   arg2,
    /* verilator lint_on UNUSEDSIGNAL */
    input  wire [31:0]                   arg3,
    input  wire [`GNG_N_ACTIVE_BITS-1:0] n_active,
    input  wire [`GNG_RATE_BITS-1:0]     rate_win,
    input  wire [`GNG_RATE_BITS-1:0]     rate_neigh,
    input  wire [`GNG_GAIN_BITS-1:0]     inv_decay,  // 1 / decay, Q2.30 in [1, 2) (gng_loop holds it there)
    input  wire [`GNG_DIST2_BITS-1:0]    min_dist2,
    input  wire                          mark_push,
    input  wire                          mark_kill,
    input  wire                          mark_late,  // a kill pushed now goes to the late list
    input  wire [31:0]                   mark_word,
    input  wire                          hold,       // a search's result waits while high
    input  wire                          tick,       // a working cycle of the loop (the root unit counts them)
    input  wire                          auto_ok,    // a search's release starts the next search sweep (cmd)
    output wire                          busy,
    output reg                           done,
    output reg                           res_ready,  // a search's res_win is valid (one cycle, before done)
    output reg                           res_auto,   // with res_ready: the next sweep started at the release
    output reg  [31:0]                   res_win,
    output reg                           res_upd,    // with res_win: found, not skipped, winner != second
    output reg  [31:0]                   res_max,
    output reg  [`GNG_ERR_BITS-1:0]      res_maxerr,
    output reg  [`GNG_DSUM_BITS-1:0]     dsum,
    output reg  [`GNG_COORD_BITS-1:0]    res_x,
    output reg  [`GNG_COORD_BITS-1:0]    res_y,
    output reg  [`GNG_ERR_BITS-1:0]      res_err,
    output reg                           res_valid,
    output reg  [`GNG_GAIN_BITS-1:0]     gain        // H: the errors' gain (E = e' / H), final at each done
);
    localparam CW = `GNG_COORD_BITS;
    localparam EW = `GNG_ERR_BITS;
    localparam RW = `GNG_RATE_BITS;
    localparam DW = `GNG_DIST2_BITS;
    localparam SW = `GNG_SQRT_BITS;
    localparam FRAC = `GNG_COORD_FRAC_BITS;
    localparam RFRAC = `GNG_RATE_FRAC_BITS;
    localparam SFRAC = `GNG_SEARCH_FRAC_BITS;       // the search on Q12.5: node floored, sample exact
    localparam SSH = `GNG_SEARCH_SHIFT;             // node coordinate bits dropped before the difference
    localparam XW = `GNG_SEARCH_DIFF_BITS;          // the difference, signed: 18 bits, a DSP48E1 port
    localparam SUMW = DW - 2 * SSH;                 // the sum of the two squares, before << 2*SSH
    localparam IW = $clog2(N_MAX);
    localparam ROWS = N_MAX / LANES;
    localparam ROWW = (ROWS > 1) ? $clog2(ROWS) : 1;
    localparam CNTW = $clog2(ROWS + 1);
    localparam LB = $clog2(LANES);
    localparam FL = `GNG_SWEEP_LEAF_LANES;  // lanes a leaf of the lane tree merges, from 2 * FL lanes on
    localparam FW = (LANES >= 2 * FL);      // the lane tree's leaves are FL-way
    localparam TLB = FW ? LB - $clog2(FL) + 1 : (LB > 0) ? LB : 1;   // the lane tree's levels (see the tree)
    localparam KN = 1 + SUMW + IW;    // nearest key {invalid, dist2 >> 2*SSH, index}: dist2's low 2*SSH bits are 0
    localparam KM = 1 + EW + IW;      // arg-max key {valid, error, ~index}
    localparam LM = `GNG_LIST_MAX;
    localparam MEB = `GNG_MARK_ENTRY_BITS;
    localparam GB = `GNG_GAIN_BITS;
    localparam GF = `GNG_GAIN_FRAC_BITS;
    localparam [GB-1:0] GAIN_ONE = 1 << GF;
    localparam UM = `GNG_DEG_MAX + 1;   // the nodes a sweep moves: the winner's neighbours, the winner
    localparam MVB = $clog2(UM - 1);    // an index into the list's moves
    localparam U_RW = 9;                // the fix-up unit's stages from its read (u0) to its write (u9)
    localparam GM = `GNG_FIXUP_EARLY_GATE;  // an early sweep's unit starts this many row cycles in at least
    localparam UCW = (CNTW > 5) ? CNTW : 5;

    // parameter checks at elaboration (an unknown module names the broken rule in the error)
    generate
        if (LANES < 1 || LANES > 64 || (LANES & (LANES - 1)) != 0) begin : g_bad_lanes
            GNG_LANES_must_be_a_power_of_two_in_1_to_64 bad_parameter();
        end
        if (N_MAX < LANES || N_MAX > (1 << MEB) || (N_MAX & (N_MAX - 1)) != 0) begin : g_bad_n_max
            GNG_N_MAX_must_be_a_power_of_two_from_LANES_to_2_pow_MARK_ENTRY_BITS bad_parameter();
        end
        if (U_RW + 2 != `GNG_FIXUP_PIPE) begin : g_bad_fixup_pipe
            GNG_FIXUP_PIPE_must_be_the_fixup_units_stages_plus_2 bad_parameter();
        end
        if (UM > U_RW || UM < 3 || UM + 1 > `GNG_LIST_MAX) begin : g_bad_fixup
            GNG_DEG_MAX_plus_1_must_be_3_to_9_the_fixup_units_read_to_write_distance bad_parameter();
        end
        if (`GNG_GAIN_BITS != 32 || `GNG_GAIN_FRAC_BITS != 30 || `GNG_SQRT_BITS != 21) begin : g_bad_gain
            GNG_GAIN_must_be_Q2_30_and_the_root_21_bits_as_the_split_products_assume bad_parameter();
        end
        if (FL != 4) begin : g_bad_leaf
            GNG_SWEEP_LEAF_LANES_must_be_4_the_only_leaf_width_verified bad_parameter();
        end
        if (`GNG_SQRT_CYCLES + `GNG_ADD_READY_CYCLES > 32) begin : g_bad_root_wait
            GNG_SQRT_CYCLES_plus_ADD_READY_CYCLES_must_fit_the_root_units_5_bit_wait bad_parameter();
        end
    endgenerate

    localparam S_IDLE = 4'd0, S_SWEEP = 4'd1, S_DRAIN = 4'd2, S_HOLD = 4'd3, S_RWAIT = 4'd4,
               S_NODE1 = 4'd6, S_NODE2 = 4'd7, S_CLEAR = 4'd8, S_DONE = 4'd9;
    localparam PW = SW + 2;                           // a pending add's value: floor(root * H) < 4 * 2**SW
    localparam AW_ = PW + 1;                          // an applied add: one value, or two summed
    localparam DLO = (SUMW + 1) / 2;                 // the fix-up unit adds its distance in two halves
    localparam [KN-1:0] NEAR_NONE = {KN{1'b1}};     // neutral keys: no node, never chosen
    localparam [KM-1:0] MAX_NONE = {KM{1'b0}};
    localparam DRAIN_CYCLES = `GNG_SWEEP_PIPE + TLB;  // last row read to the merged result
    localparam DSH = `GNG_DSUM_BITS / 2;             // the distance sum is accumulated in two halves

    // ---------------------------------------------------------------- control state
    reg [3:0]     state;
    /* verilator lint_off UNUSEDSIGNAL */
    reg [31:0]    cmd_r;          // spare command bits are ignored
    /* verilator lint_on UNUSEDSIGNAL */
    reg [CNTW-1:0] rd_row;
    reg [CNTW-1:0] last_row;
    reg [4:0]     drain;
    reg           s1_valid, a_valid, b_valid, c_valid;
    reg [ROWW-1:0] s1_row, a_row, b_row, c_row;
    reg [`GNG_SAMPLE_BITS-1:0] prev_x, prev_y;
    reg           win_pend;
    reg [IW-1:0]  win_idx;
    reg [KN-1:0]  run1, run2;
    reg [KM-1:0]  run_max;
    reg [MEB-1:0] list_idx [0:LM-1];
    reg           list_k [0:LM-1];
    reg [4:0]     list_len;
    reg [MEB-1:0] late_idx [0:LM-1];  // late kills (early start), the mark list once the result is released
    reg [4:0]     late_len;
    // the fix-up unit (below): the moves (mv: the list's, or late ones during an early sweep), the pending
    // winner still to issue (u_wp), the next move to issue (u_mvj), the early sweep's gate (ucnt counts
    // its row and drain cycles up to u_gate), its pipeline u0 .. u9, its top two, its busy flag delayed
    reg [IW-1:0]  mv_idx [0:UM-2];
    reg [4:0]     mv_len;
    reg           u_wp, sw_early;
    reg [4:0]     u_mvj;
    reg [UCW-1:0] ucnt, u_gate;
    reg [UM-2:0]  hmv;                // the lanes' pair holds this late move (stale: a replay)
    reg           w0_r;               // a pre_go sweep's pending winner is in row 0, read unmasked
    reg           hw0;                // ... and the lanes' pair holds it (stale: a replay)
    reg           pre_r;              // pre_go last cycle: this release starts the sweep whose row 0 is in
    reg           u0_v, u1_v, u2_v, u3_v, u4_v, u5_v, u6_v, u7_v, u8_v, u9_v;
    reg           u0_w, u1_w, u2_w;
    reg [IW-1:0]  u0_i, u1_i, u2_i, u3_i, u4_i, u5_i, u6_i, u7_i, u8_i;
    reg [CW-1:0]  u2_x, u2_y, u3_x, u3_y, u4_x, u4_y, u5_x, u5_y, u6_x, u6_y, u7_x, u7_y, u8_x, u8_y, u9_x, u9_y;
    reg           u2_nv, u3_nv, u4_nv, u5_nv, u6_nv, u7_nv, u8_nv;   // the node's valid bit
    (* keep *) reg signed [CW:0] u3_dx, u3_dy;   // keep: the registers around the multipliers
    (* keep *) reg [RW-1:0] u3_r;
    (* keep *) reg [CW:0] u4_tx, u4_ty;
    (* keep *) reg signed [XW-1:0] u6_dx, u6_dy;
    (* keep *) reg [SUMW-1:0] u7_sx, u7_sy;
    reg [DLO:0]   u8_lo;
    reg [SUMW-DLO-1:0] u8_hi;
    reg [KN-1:0]  u9_k, t1, t2;
    reg [ROWW-1:0] u9_row;
    reg [LB > 0 ? LB-1 : 0:0] u9_lane;
    reg           ub1;
    reg           hit_r;              // the winner or second is a late kill (registered from run1, run2)
    reg           replay;             // the pass running is a replay
    // pending error adds, two slots: node, renormalisations so far (nr), seen by a search start, value
    // ready, floor(root * H); app: the slots the sweep running applies, xv their values (same node: summed)
    reg [1:0]     pa_v, pa_old, pa_rdy, app;
    wire [1:0]    pa_seen = pa_v & pa_old;  // the slots a search start has seen (a search sweep applies these)
    reg [IW-1:0]  pa_idx [0:1];
    reg [1:0]     pa_nd [0:1];
    reg [PW-1:0]  pa_val [0:1];
    reg           same_r;
    reg [AW_-1:0] xv0, xv1;
    reg           dsh;                // the sweep renormalises: it started with decay and H >= 2
    reg           step_nx;            // the decay step of a sweep started from a release, next cycle
    reg           shr;                // its lanes shift (not in a replay), registered for stage B
    // the gain step after a decay sweep's start: gh = H, halved if it was 2 or more, times INV_DECAY in two
    // halves on one multiplier (gi: the low half, then the high one), their sum in two carry chains, H
    // written (gc 1..4)
    (* keep *) reg [GB-1:0] gh;
    (* keep *) reg [GB/2-1:0] gi;     // a register, so no mux sits before the multiplier
    (* keep *) reg [GB+GB/2-1:0] gm;  // gh * (a 16-bit half of INV_DECAY)
    reg [GB-1:0]  gl;                 // the low half's product >> 16 (its low bits cannot carry)
    /* verilator lint_off UNUSEDSIGNAL */  // the sum's bits below H's are floored away
    reg [GB/2+8-1:0] gt_lo;           // bits 0..23 of gm + gl, then their carry
    /* verilator lint_on UNUSEDSIGNAL */
    reg           gt_c;
    reg [2:0]     gc;
    // the root unit: the distance sum in two halves, the root times the search's H into a slot
    reg [1:0]     rt_st;
    // from a root's start to its add's values ready, in working cycles (`tick`): a cycle the loop does not
    // count (waiting for a sample) does not shorten the wait of a result or a sweep behind it
    reg [4:0]     rt_wait;
    wire          rt_busy = (rt_wait != 5'd0);
    localparam [4:0] RT_WAIT = `GNG_SQRT_CYCLES + `GNG_ADD_READY_CYCLES - 1;
    reg           rt_has;
    reg           rt_slot;
    reg           dcarry;
    // rows a sweep covers, precomputed from n_active (stable a cycle before any start)
    reg [`GNG_N_ACTIVE_BITS-1:0] nm1_r;
    reg           nz_r, big_r;

    wire [2:0]  op = cmd_r[`GNG_CMD_OP_LSB +: `GNG_CMD_OP_BITS];
    wire        f_search = cmd_r[`GNG_CMD_SEARCH_BIT];
    wire [`GNG_SAMPLE_BITS-1:0] smp_x = cmd_r[`GNG_CMD_X_LSB +: `GNG_SAMPLE_BITS];
    wire [`GNG_SAMPLE_BITS-1:0] smp_y = cmd_r[`GNG_CMD_Y_LSB +: `GNG_SAMPLE_BITS];
    // the lanes' sample (stage A): the command offered a cycle before (smp_n) for pre_go's row 0, read
    // before the start takes the command
    reg  [`GNG_SAMPLE_BITS-1:0] smp_n_x, smp_n_y;
    wire [`GNG_SAMPLE_BITS-1:0] smp_ax = pre_r ? smp_n_x : smp_x;
    wire [`GNG_SAMPLE_BITS-1:0] smp_ay = pre_r ? smp_n_y : smp_y;
    // one node's slot: the argument of WRITE/READ
    wire [IW-1:0] node_sel = arg0[IW-1:0];
    wire [ROWW-1:0] node_row;
    wire [LB > 0 ? LB-1 : 0:0] node_lane;
    generate
        if (LANES > 1) begin : g_split
            assign node_lane = node_sel[LB-1:0];
            if (ROWS > 1) begin : f_rows
                assign node_row = node_sel[IW-1:LB];
            end else begin : g_one_row
                assign node_row = 1'b0;
            end
        end else begin : g_single
            assign node_lane = 1'b0;
            assign node_row = node_sel;
        end
    endgenerate

    // rows a sweep covers: ceil(clamp(n_active, 1, N_MAX) / LANES), so the last row is
    // (clamp(n_active, 1, N_MAX) - 1) / LANES
    /* verilator lint_off UNUSEDSIGNAL */
    wire [`GNG_N_ACTIVE_BITS-1:0] nm1_sh = nm1_r >> LB;
    /* verilator lint_on UNUSEDSIGNAL */
    wire [CNTW-1:0] last_row_next = !nz_r ? {CNTW{1'b0}} :
                                    big_r ? ROWS[CNTW-1:0] - 1'b1 : nm1_sh[CNTW-1:0];

    assign busy = (state != S_IDLE);

    // ---------------------------------------------------------------- per-lane datapath
    // Every register-to-register path is at most 10 Xilinx cells (Yosys ltp after synth_xilinx): a 42-bit
    // comparison is a LUT and four CARRY4s, so each cycle holds at most one comparison or one adder of up
    // to ~24 bits, plus a mux or two. Each lane holds a coordinate memory {y, x} and an error memory
    // {error} (the valid bits in LUT RAM). The lanes move nothing: the fix-up unit below moves the nodes
    // the sweep moves, through the coordinate memory's second port, and for those nodes the lane's
    // nearest key is neutral (its arg-max key is not: the errors are the lane's). A row read in cycle c0
    // goes through:
    //   A (c1): BRAM output; the marks' match (and the pending adds'); difference to the new sample, on
    //           Q12.5 (XW bits)
    //   B (c2): the renormalising shift of the error (a mux), its high part + 1; squares (XW x XW: one
    //           DSP48E1 each)
    //   C (c3): kill, the pending add (its low bits' carry picks the high part); the lane's keys: the
    //           nearest key's dx^2 + dy^2 in one carry chain (dist2 >> 2*SSH, whose low bits are 0;
    //           neutral for a moved node), the arg-max key with the error and valid bit stage D writes
    //   D (c4): write-back of the error
    // then one cycle per level of the lane tree (TLB levels: log2 L - 1 from 8 lanes on, else max(1,
    // log2 L)), one for the running merge and one for the merge with the fix-up unit's top two: the result
    // includes row c0 from cycle c0 + 6 + levels (SWEEP_PIPE + levels after the last row read, the cycle
    // after).
    // The registers before and after each multiplier carry (* keep *): Yosys would otherwise pack them
    // into the DSP48E1 (AREG/BREG/PREG), and ltp counts a DSP48E1 as one combinational cell whatever it
    // holds, so the packed design would show paths that are in fact cut by registers.
    wire [LANES*KN-1:0] keys_near;
    wire [LANES*KM-1:0] keys_max;
    // the drain reads row 0 (rd_row is 0 from the last row read on): the first row of a search sweep started
    // from the release at a finish (row0_go), read in the release's own cycle
    wire            rd_en = (state == S_SWEEP) || (state == S_NODE1) || (state == S_DRAIN);
    // the row being read: row 1 in the release's cycle after pre_go (row 0 was read the cycle before)
    wire [ROWW-1:0] rd_cur = pre_r ? {{(ROWW-1){1'b0}}, 1'b1} : rd_row[ROWW-1:0];
    wire [ROWW-1:0] rd_addr = node_path ? node_row : rd_cur;
    wire [ROWW-1:0] wr_addr = (state == S_CLEAR) ? rd_row[ROWW-1:0] :
                              node_path ? node_row : c_row;
    wire [LANES*2*CW-1:0] qb_c_all;   // the coordinate memories' second port (the fix-up unit, READ)
    wire [LANES-1:0]    qb_v_all;
    wire [LANES*EW-1:0] q_e_all;
    wire [LANES-1:0]    q_v_all;
    // the node write path (WRITE), one lane at a time
    wire          node_path = (state == S_NODE1);
    wire          node_we = (state == S_NODE1 && op == `GNG_OP_WRITE);
    // the coordinate memories' second port, one address and one data word broadcast to all lanes, a write
    // enable per lane: CLEAR (every lane), WRITE (one lane), the fix-up unit's write-back (its node's lane)
    // and reads (the unit's node, READ's node)
    wire [ROWW-1:0] pb_addr = (state == S_CLEAR) ? rd_row[ROWW-1:0] : node_path ? node_row :
                              u9_v ? u9_row : u0_row;
    wire [2*CW-1:0] pb_data = (state == S_CLEAR) ? {2*CW{1'b0}} : node_path ? {arg2[CW-1:0], arg1[CW-1:0]} :
                              {u9_y, u9_x};
    wire            pb_re = node_path || u0_v;
    // the search's result: the final merge (below) of the lanes' running pair with the fix-up unit's top two
    /* verilator lint_off UNUSEDSIGNAL */  // fm1's invalid bit: found2 is fm2's
    reg [KN-1:0]  fm1, fm2;
    /* verilator lint_on UNUSEDSIGNAL */
    wire [DW-1:0] win_d2 = {fm1[IW +: SUMW], {(2 * SSH){1'b0}}};  // back to Q25.16
    wire          found2 = !fm2[KN-1];
    wire          skip = (win_d2 < min_dist2);
    // marks and the pending winner: the row part of each entry is compared once for all lanes, a cycle
    // ahead against the row being read (rd_row, which s1_row takes), so stage A starts from a register;
    // the list and the pending winner do not change while a sweep reads its rows. In the drain (row 0
    // read for a row0_go start) they are the next sweep's: no marks (an auto start's all come late), the
    // winner being released (found2, not skipped: fm1), the adds `app` and `same_r` take in the drain
    reg [LM-1:0] row_hit;
    reg          win_row_hit;
    reg [1:0]    add_row_hit;       // the same for the pending adds the sweep applies
    wire         drn = (state == S_DRAIN);
    /* verilator lint_off UNUSEDSIGNAL */
    wire [31:0]  win_row_w = {{(32-IW){1'b0}}, drn ? fm1[IW-1:0] : win_idx} >> LB;
    wire [31:0]  add_row_w0 = {{(32-IW){1'b0}}, pa_idx[0]} >> LB;
    wire [31:0]  add_row_w1 = {{(32-IW){1'b0}}, pa_idx[1]} >> LB;
    /* verilator lint_on UNUSEDSIGNAL */
    integer r;
    always @(posedge clk) begin
        for (r = 0; r < LM; r = r + 1)
            row_hit[r] <= !drn && (r < list_len) && (list_idx[r][MEB-1:LB] == {{(MEB-LB-ROWW){1'b0}}, rd_cur});
        win_row_hit <= (drn ? finish && found2 && !skip : win_pend) && (win_row_w[ROWW-1:0] == rd_cur);
        add_row_hit[0] <= app[0] && (add_row_w0[ROWW-1:0] == rd_cur);
        add_row_hit[1] <= app[1] && !same_r && (add_row_w1[ROWW-1:0] == rd_cur);
    end

    genvar g;
    generate
        for (g = 0; g < LANES; g = g + 1) begin : lane
            // {y, x} (40 bits; the second port reads and writes: a true dual-port block RAM), {error} (32
            // bits, one write port: a simple dual-port block RAM), the valid bits in LUT RAM (two reads)
            (* ram_style = "block" *) reg [2*CW-1:0] mem_c [0:ROWS-1];
            (* ram_style = "block" *) reg [EW-1:0] mem_e [0:ROWS-1];
            reg          mem_v [0:ROWS-1];
            reg [2*CW-1:0] q_c, qb_c;
            reg [EW-1:0] q_e;
            reg          q_v, qb_v;
            /* verilator lint_off UNUSEDSIGNAL */  // the search drops the low SEARCH_SHIFT bits
            wire [CW-1:0] q_x = q_c[CW-1:0];
            wire [CW-1:0] q_y = q_c[2*CW-1:CW];
            /* verilator lint_on UNUSEDSIGNAL */

            localparam [31:0] G32 = g;

            // stage A: pending operations on the row just read (row match shared by all lanes)
            reg is_n, is_k;
            integer k;
            always @* begin
                is_n = 1'b0;
                is_k = 1'b0;
                for (k = 0; k < LM; k = k + 1) begin
                    if (row_hit[k] && (LANES == 1 || list_idx[k][LB > 0 ? LB-1 : 0:0] == G32[LB > 0 ? LB-1 : 0:0])) begin
                        if (list_k[k]) is_k = 1'b1;
                        else is_n = 1'b1;
                    end
                end
            end
            wire is_w = win_row_hit && (LANES == 1 || win_idx[LB > 0 ? LB-1 : 0:0] == G32[LB > 0 ? LB-1 : 0:0]);
            wire is_a0 = add_row_hit[0] && (LANES == 1 || pa_idx[0][LB > 0 ? LB-1 : 0:0] == G32[LB > 0 ? LB-1 : 0:0]);
            wire is_a1 = add_row_hit[1] && (LANES == 1 || pa_idx[1][LB > 0 ? LB-1 : 0:0] == G32[LB > 0 ? LB-1 : 0:0]);
            wire signed [XW-1:0] dx2 = $signed({1'b0, smp_ax, {SFRAC{1'b0}}}) - $signed({1'b0, q_x[CW-1:SSH]});
            wire signed [XW-1:0] dy2 = $signed({1'b0, smp_ay, {SFRAC{1'b0}}}) - $signed({1'b0, q_y[CW-1:SSH]});
            (* keep *) reg signed [XW-1:0] a_dx, a_dy;  // keep: the registers around the multipliers
            reg [EW-1:0] a_e;                           //   stay in the fabric (see the note above)
            reg          a_v, a_mv, a_k;
            reg [AW_-1:0] a_add;                      // the error add of this node (0: none)
            always @(posedge clk) begin
                a_add <= is_a0 ? xv0 : (is_a1 ? xv1 : {AW_{1'b0}});
                a_dx <= dx2;
                a_dy <= dy2;
                a_e <= q_e;
                a_v <= q_v;
                a_mv <= is_w || is_n;
                a_k <= is_k;
            end

            // stage B: squares; the error, shifted right by one when the sweep renormalises (no
            // multiplier: the decay is in the gain H), with its high part + 1 and all-ones flag ready for
            // the add in stage C (the add's low AW_ bits then take one short carry chain)
            /* verilator lint_off UNUSEDSIGNAL */
            wire signed [2*XW-1:0] sq_x = a_dx * a_dx;
            wire signed [2*XW-1:0] sq_y = a_dy * a_dy;
            wire [EW-1:0] e_sh = shr ? {1'b0, a_e[EW-1:1]} : a_e;
            wire [EW-AW_-1:0] e_hi = e_sh[AW_ +: EW-AW_];
            /* verilator lint_on UNUSEDSIGNAL */
            (* keep *) reg [SUMW-1:0] b_sx, b_sy;   // each square < 2^(2*XW-2): the sum fits SUMW
            reg [EW-1:0] b_ep;
            reg [EW-AW_-1:0] b_hi1;
            reg          b_ones;
            reg [AW_-1:0] b_add;
            reg          b_v, b_mv, b_k;
            always @(posedge clk) begin
                b_sx <= sq_x[SUMW-1:0];
                b_sy <= sq_y[SUMW-1:0];
                b_ep <= e_sh;
                b_hi1 <= e_hi + 1'b1;
                b_ones <= &e_hi;
                b_add <= a_add;
                b_v <= a_v;
                b_mv <= a_mv;
                b_k <= a_k;
            end

            // stage C: kill, the error add (saturating); the lane's keys: the sum of the squares in one
            // carry chain (dist2 >> 2*SSH, whose low bits are 0), the neutral keys (no row; the nearest key
            // of a node the sweep moves: the fix-up unit has its key) through the key registers' own
            // synchronous set and reset, so no mux follows the chain; the arg-max key {valid, error,
            // ~index} holds the error and valid bit stage D writes back
            wire [AW_:0] e_lo = {1'b0, b_ep[AW_-1:0]} + {1'b0, b_add};
            wire [EW-1:0] e_next = b_k ? {EW{1'b0}} : !e_lo[AW_] ? {b_ep[EW-1:AW_], e_lo[AW_-1:0]} :
                                   b_ones ? {EW{1'b1}} : {b_hi1, e_lo[AW_-1:0]};
            /* verilator lint_off UNUSEDSIGNAL */
            wire [31:0] nodeb_w = ({{(32-ROWW){1'b0}}, b_row} << LB) | G32;
            /* verilator lint_on UNUSEDSIGNAL */
            wire [IW-1:0] nodeb = nodeb_w[IW-1:0];
            (* keep *) reg [KN-1:0] k_near;   // keep: not packed into the DSP48E1s of the squares
            reg [KM-1:0] k_max;
            always @(posedge clk) begin
                if (rst || !b_valid || b_mv)
                    k_near <= NEAR_NONE;
                else
                    k_near <= {~(b_v && !b_k), b_sx + b_sy, nodeb};
                if (rst || !b_valid)
                    k_max <= MAX_NONE;
                else
                    k_max <= {b_v && !b_k, e_next, ~nodeb};
            end

            // stage D: write-back of the error
            wire          we = (state == S_CLEAR) || (node_we && node_lane == g) ||
                               (c_valid && state != S_CLEAR && !node_path);
            wire [EW-1:0] wdat_e = (state == S_CLEAR) ? {EW{1'b0}} : (state == S_NODE1) ? arg3[EW-1:0] : k_max[IW +: EW];
            wire          wv = (state == S_CLEAR) ? 1'b0 : (state == S_NODE1) ? arg0[`GNG_ARG0_VALID_BIT] : k_max[KM-1];
            wire          we_b = (state == S_CLEAR) || (node_we && node_lane == g) || (u9_v && u9_lane == g);

            always @(posedge clk) begin
                if (we) begin
                    mem_e[wr_addr] <= wdat_e;
                    mem_v[wr_addr] <= wv;
                end
                if (rd_en) begin
                    q_c <= mem_c[rd_addr];
                    q_e <= mem_e[rd_addr];
                    q_v <= mem_v[rd_addr];
                end
            end
            always @(posedge clk) begin  // the coordinates' second port
                if (we_b) mem_c[pb_addr] <= pb_data;
                if (pb_re) begin
                    qb_c <= mem_c[pb_addr];
                    qb_v <= mem_v[pb_addr];
                end
            end

            assign keys_near[g*KN +: KN] = k_near;
            assign keys_max[g*KM +: KM] = k_max;
            assign qb_c_all[g*2*CW +: 2*CW] = qb_c;
            assign qb_v_all[g] = qb_v;
            assign q_e_all[g*EW +: EW] = q_e;
            assign q_v_all[g] = q_v;
        end
    endgenerate

    // ---------------------------------------------------------------- one lane's node
    // READ results, the fix-up unit's node: an AND-OR select on the lane number registered a cycle before
    // (node_sel is stable from the cycle before each use), so no index arithmetic or barrel shifter sits
    // between registers. The coordinates come through the second port (one select for the unit and
    // READ), the error and valid bit through the first
    reg [LB > 0 ? LB-1 : 0:0] lane_r, lane_b;
    reg [2*CW-1:0] sel_c;
    reg [EW-1:0] sel_e;
    reg          sel_v, sel_bv;
    integer u;
    always @* begin
        sel_c = {2*CW{1'b0}};
        sel_e = {EW{1'b0}};
        sel_v = 1'b0;
        sel_bv = 1'b0;
        for (u = 0; u < LANES; u = u + 1) begin
            sel_c = sel_c | (qb_c_all[u*2*CW +: 2*CW] & {2*CW{LANES == 1 || lane_b == u[LB > 0 ? LB-1 : 0:0]}});
            sel_bv = sel_bv | (qb_v_all[u] & (LANES == 1 || lane_b == u[LB > 0 ? LB-1 : 0:0]));
            sel_e = sel_e | (q_e_all[u*EW +: EW] & {EW{LANES == 1 || lane_r == u[LB > 0 ? LB-1 : 0:0]}});
            sel_v = sel_v | (q_v_all[u] & (LANES == 1 || lane_r == u[LB > 0 ? LB-1 : 0:0]));
        end
    end
    // ---------------------------------------------------------------- lane tree and running merge
    // A heap-ordered tree: a left subtree always holds lower node indices than its right sibling, and
    // earlier rows lower ones than the current row, so comparing {invalid, dist2} (or {valid, error})
    // with ties going left gives the lowest index among equals without comparing indices.
    // Each internal node h registers its two children's results and their three comparisons; its own
    // result is then a mux of those registers, compared in the same cycle by its parent: one comparison
    // per cycle and per level. From 2 * SWEEP_LEAF_LANES = 8 lanes on, the leaves are four-way: each
    // registers its four lanes' keys with one-hot selects of their first and second (and largest error)
    // decoded from their six comparisons in the same cycle (a key's first when it beats the other three,
    // second when it beats two; ties go to the lower lane), so its result is an AND-OR of registers and
    // the tree has log2 L - 1 levels; the root stays binary. Below 8 lanes the tree is binary with
    // TB = max(LANES, 2) leaves (one lane pads a neutral leaf), so the root always has registered
    // children for the running merge below.
    // (Behavioural arrays rather than a net per node: Icarus runs it faster.)
    // Rows between sweeps carry neutral keys (NEAR_NONE, MAX_NONE), which never change a result.
    localparam TB = FW ? LANES / FL : (1 << TLB);  // the binary tree's leaves
    localparam NG = FW ? LANES / FL : 1;           // four-way leaves (one unused below 2 * FL lanes)
    localparam NODES = 2 * TB - 1;
    reg [KN-1:0] o1 [0:NODES-1];     // each node's nearest and second (combinational)
    reg [KN-1:0] o2 [0:NODES-1];
    reg [KM-1:0] om [0:NODES-1];     // each node's largest error (combinational)
    reg [KN-1:0] ra1 [0:NODES-1];    // internal nodes: left child's pair, right child's pair
    reg [KN-1:0] ra2 [0:NODES-1];
    reg [KN-1:0] rb1 [0:NODES-1];
    reg [KN-1:0] rb2 [0:NODES-1];
    reg [2:0]    rc [0:NODES-1];     // {a1 <= b1, a2 <= b1, a1 <= b2}
    reg [KM-1:0] rma [0:NODES-1];
    reg [KM-1:0] rmb [0:NODES-1];
    reg          rmc [0:NODES-1];    // ma >= mb
    reg [KN-1:0] fk [0:FL*NG-1];     // four-way leaves: their lanes' keys, registered
    reg [KM-1:0] fkm [0:FL*NG-1];
    reg [FL-1:0] fs1 [0:NG-1];       // one-hot: the first, the second, the largest error
    reg [FL-1:0] fs2 [0:NG-1];
    reg [FL-1:0] fsm [0:NG-1];
    reg [KN-1:0] f1 [0:NG-1];        // their results (AND-OR of the registers)
    reg [KN-1:0] f2 [0:NG-1];
    reg [KM-1:0] fm [0:NG-1];
    wire [FL*NG*KN-1:0] fkn;         // the four-way leaves' lanes (neutral below 2 * FL lanes: unused)
    wire [FL*NG*KM-1:0] fkx;
    generate
        if (FW) begin : g_four
            assign fkn = keys_near;
            assign fkx = keys_max;
        end else begin : g_two
            assign fkn = {(FL*NG){NEAR_NONE}};
            assign fkx = {(FL*NG){MAX_NONE}};
        end
    endgenerate
    integer h, fq, fq2, nw, mw;
    always @* begin
        for (h = 0; h < NG; h = h + 1) begin
            f1[h] = {KN{1'b0}};
            f2[h] = {KN{1'b0}};
            fm[h] = {KM{1'b0}};
            for (fq = 0; fq < FL; fq = fq + 1) begin
                f1[h] = f1[h] | (fk[FL*h+fq] & {KN{fs1[h][fq]}});
                f2[h] = f2[h] | (fk[FL*h+fq] & {KN{fs2[h][fq]}});
                fm[h] = fm[h] | (fkm[FL*h+fq] & {KM{fsm[h][fq]}});
            end
        end
        for (h = 0; h < NODES; h = h + 1) begin
            if (h >= TB - 1 && FW) begin
                o1[h] = f1[h - (TB - 1)];
                o2[h] = f2[h - (TB - 1)];
                om[h] = fm[h - (TB - 1)];
            end else if (h >= TB - 1) begin
                o1[h] = (h - (TB - 1) < LANES) ? keys_near[(h - (TB - 1))*KN +: KN] : NEAR_NONE;
                o2[h] = NEAR_NONE;
                om[h] = (h - (TB - 1) < LANES) ? keys_max[(h - (TB - 1))*KM +: KM] : MAX_NONE;
            end else begin
                o1[h] = rc[h][2] ? ra1[h] : rb1[h];
                o2[h] = rc[h][2] ? (rc[h][1] ? ra2[h] : rb1[h]) : (rc[h][0] ? ra1[h] : rb2[h]);
                om[h] = rmc[h] ? rma[h] : rmb[h];
            end
        end
    end
    // the four-way leaves: lane FL h + q beats FL h + q2 (q < q2) on a tie, so a key's wins over the
    // other FL - 1 are its rank: FL - 1 the first, FL - 2 the second
    reg [FL-1:0] fn1 [0:NG-1];       // the selects being registered
    reg [FL-1:0] fn2 [0:NG-1];
    reg [FL-1:0] fnm [0:NG-1];
    always @* begin
        for (h = 0; h < NG; h = h + 1) begin
            for (fq = 0; fq < FL; fq = fq + 1) begin
                nw = 0;
                mw = 0;
                for (fq2 = 0; fq2 < FL; fq2 = fq2 + 1) begin
                    if (fq2 != fq) begin
                        if (fq < fq2 ? fkn[(FL*h+fq)*KN+IW +: KN-IW] <= fkn[(FL*h+fq2)*KN+IW +: KN-IW]
                                     : fkn[(FL*h+fq)*KN+IW +: KN-IW] < fkn[(FL*h+fq2)*KN+IW +: KN-IW])
                            nw = nw + 1;
                        if (fq < fq2 ? fkx[(FL*h+fq)*KM+IW +: KM-IW] >= fkx[(FL*h+fq2)*KM+IW +: KM-IW]
                                     : fkx[(FL*h+fq)*KM+IW +: KM-IW] > fkx[(FL*h+fq2)*KM+IW +: KM-IW])
                            mw = mw + 1;
                    end
                end
                fn1[h][fq] = (nw == FL - 1);
                fn2[h][fq] = (nw == FL - 2);
                fnm[h][fq] = (mw == FL - 1);
            end
        end
    end
    always @(posedge clk) begin
        for (h = 0; h < NG; h = h + 1) begin
            for (fq = 0; fq < FL; fq = fq + 1) begin
                if (rst) begin
                    fk[FL*h+fq] <= NEAR_NONE;
                    fkm[FL*h+fq] <= MAX_NONE;
                end else begin
                    fk[FL*h+fq] <= fkn[(FL*h+fq)*KN +: KN];
                    fkm[FL*h+fq] <= fkx[(FL*h+fq)*KM +: KM];
                end
            end
            if (rst) begin  // neutral keys all round: lane 0 first, lane 1 second
                fs1[h] <= {{(FL-1){1'b0}}, 1'b1};
                fs2[h] <= {{(FL-2){1'b0}}, 2'b10};
                fsm[h] <= {{(FL-1){1'b0}}, 1'b1};
            end else begin
                fs1[h] <= fn1[h];
                fs2[h] <= fn2[h];
                fsm[h] <= fnm[h];
            end
        end
    end
    always @(posedge clk) begin
        for (h = 0; h < TB - 1; h = h + 1) begin
            if (rst) begin
                ra1[h] <= NEAR_NONE;
                ra2[h] <= NEAR_NONE;
                rb1[h] <= NEAR_NONE;
                rb2[h] <= NEAR_NONE;
                rc[h] <= 3'b111;
                rma[h] <= MAX_NONE;
                rmb[h] <= MAX_NONE;
                rmc[h] <= 1'b1;
            end else begin
                ra1[h] <= o1[2*h+1];
                ra2[h] <= o2[2*h+1];
                rb1[h] <= o1[2*h+2];
                rb2[h] <= o2[2*h+2];
                rc[h] <= {o1[2*h+1][KN-1:IW] <= o1[2*h+2][KN-1:IW],
                          o2[2*h+1][KN-1:IW] <= o1[2*h+2][KN-1:IW],
                          o1[2*h+1][KN-1:IW] <= o2[2*h+2][KN-1:IW]};
                rma[h] <= om[2*h+1];
                rmb[h] <= om[2*h+2];
                rmc[h] <= om[2*h+1][KM-1:IW] >= om[2*h+2][KM-1:IW];
            end
        end
    end
    // running merge, one cycle a row: the run (left: earlier rows) and the root's pair, which is a mux of
    // the root's registers (children a, b). The run's comparisons with those children are registered
    // beside them, from the run being written and the children's results being registered: the run beats
    // the root's first when it beats both children's firsts, and its second is then picked by a select of
    // those bits and the root's own (rc), so the new run is a mux of registers, compared in the same cycle.
    // A clear (run_clear_r) sets the run neutral through its registers' set and zeroes the bits (the
    // root's pair wins, and neutral against neutral changes nothing).
    reg          w11;                // run1 beats the root's first (a1 and b1)
    reg          w21;                // run2 beats the root's first
    reg          w12;                // run1 beats the root's second (by the root's comparisons)
    reg          wm;                 // run_max >= both children's largest errors
    // the root's children's pairs being registered, without the index (ties go left)
    wire [KN-IW-1:0] ka1 = o1[1][KN-1:IW], ka2 = o2[1][KN-1:IW], kb1 = o1[2][KN-1:IW], kb2 = o2[2][KN-1:IW];
    wire [2:0]   rc_next = {ka1 <= kb1, ka2 <= kb1, ka1 <= kb2};
    // ---------------------------------------------------------------- the fix-up unit
    // The nodes the sweep moves (the marked neighbours in list order, then the pending winner: M <= UM =
    // DEG_MAX + 1), one a cycle from the sweep's first cycle on, through one pipeline: the index (u0), the
    // second port's read (its row broadcast to every lane), the coordinates selected on the lane (u2),
    // the move differences (u3), the products (u4, 2 DSP48E1s), the rounded add (u5: the lanes' former
    // arithmetic, bit for bit), the difference to the sample (u6), the squares (u7, 2 DSP48E1s), the sum's
    // halves (u8), the key with the carry (u9); in u9 the unit updates its top two (full keys, the index
    // included: its nodes come in any order) and writes the moved node back through the second port
    // (data broadcast, its lane's enable). Reads (u0) and writes (u9) of the second port never meet: u9
    // is UM cycles after u0, and the reads take M <= UM consecutive cycles. A replay moves nothing.
    /* verilator lint_off UNUSEDSIGNAL */
    wire [31:0]   u0_rw = {{(32-IW){1'b0}}, u0_i} >> LB;
    wire [31:0]   u8_rw = {{(32-IW){1'b0}}, u8_i} >> LB;
    /* verilator lint_on UNUSEDSIGNAL */
    // the unit issues while a sweep (not a replay) runs: from its start, or in an early sweep from its
    // gate on (u_gate = max(R - 1 - U_RW, FIXUP_EARLY_GATE) row and drain cycles: its writes land after the
    // lanes' last row read, so the lanes see every late move's old position whenever the move arrives)
    wire          u_act = (state == S_RWAIT || state == S_SWEEP || state == S_DRAIN) && !replay &&
                          (!sw_early || ucnt == u_gate);
    wire          u_has = u_wp || (u_mvj < mv_len);
    /* verilator lint_off UNUSEDSIGNAL */
    wire [31:0]   lr32 = {{(32-CNTW){1'b0}}, last_row_next};
    wire [31:0]   gate32 = (lr32 > U_RW + GM) ? lr32 - U_RW : GM;  // max(R - 1 - U_RW, GM)
    /* verilator lint_on UNUSEDSIGNAL */
    // a node issued now is read when the node issued U_RW cycles before writes: never in one cycle (the
    // second port has one address), so an issue waits a cycle then (only when the moves came with a gap:
    // not in the model's schedule, which the gate keeps gap-free)
    wire          u_issue = u_act && u_has && !u8_v;
    wire          u_busy = u_issue || u0_v || u1_v || u2_v || u3_v || u4_v || u5_v || u6_v || u7_v ||
                           u8_v || u9_v;
    wire [KN-1:0] u_key_next;
    wire [SUMW-DLO-1:0] u8_hi_c = u8_hi + {{(SUMW-DLO-1){1'b0}}, u8_lo[DLO]};
    assign u_key_next = {~u8_nv, u8_hi_c, u8_lo[DLO-1:0], u8_i};
    /* verilator lint_off UNUSEDSIGNAL */
    wire signed [CW+RW+1:0] u_px = u3_dx * $signed({1'b0, u3_r});
    wire signed [CW+RW+1:0] u_py = u3_dy * $signed({1'b0, u3_r});
    wire [CW:0]   u_mx = {u4_x, 1'b1} + u4_tx;
    wire [CW:0]   u_my = {u4_y, 1'b1} + u4_ty;
    wire signed [2*XW-1:0] u_sqx = u6_dx * u6_dx;
    wire signed [2*XW-1:0] u_sqy = u6_dy * u6_dy;
    /* verilator lint_on UNUSEDSIGNAL */
    wire          u_lt1 = u9_k < t1;
    wire          u_lt2 = u9_k < t2;
    always @(posedge clk) begin
        u0_i <= u_wp ? win_idx : mv_idx[u_mvj[MVB-1:0]];
        u0_w <= u_wp;
        u1_i <= u0_i;
        u1_w <= u0_w;
        lane_b <= node_path ? node_lane : u0_i[LB > 0 ? LB-1 : 0:0];
        u2_i <= u1_i;
        u2_w <= u1_w;
        {u2_y, u2_x} <= sel_c;
        u2_nv <= sel_bv;
        u3_dx <= $signed({1'b0, prev_x, {FRAC{1'b0}}}) - $signed({1'b0, u2_x});
        u3_dy <= $signed({1'b0, prev_y, {FRAC{1'b0}}}) - $signed({1'b0, u2_y});
        u3_r <= u2_w ? rate_win : rate_neigh;
        {u3_y, u3_x, u3_i, u3_nv} <= {u2_y, u2_x, u2_i, u2_nv};
        u4_tx <= u_px[RFRAC-1 +: CW+1];
        u4_ty <= u_py[RFRAC-1 +: CW+1];
        {u4_y, u4_x, u4_i, u4_nv} <= {u3_y, u3_x, u3_i, u3_nv};
        u5_x <= u_mx[CW:1];
        u5_y <= u_my[CW:1];
        {u5_i, u5_nv} <= {u4_i, u4_nv};
        u6_dx <= $signed({1'b0, smp_x, {SFRAC{1'b0}}}) - $signed({1'b0, u5_x[CW-1:SSH]});
        u6_dy <= $signed({1'b0, smp_y, {SFRAC{1'b0}}}) - $signed({1'b0, u5_y[CW-1:SSH]});
        {u6_y, u6_x, u6_i, u6_nv} <= {u5_y, u5_x, u5_i, u5_nv};
        u7_sx <= u_sqx[SUMW-1:0];
        u7_sy <= u_sqy[SUMW-1:0];
        {u7_y, u7_x, u7_i, u7_nv} <= {u6_y, u6_x, u6_i, u6_nv};
        u8_lo <= {1'b0, u7_sx[DLO-1:0]} + {1'b0, u7_sy[DLO-1:0]};
        u8_hi <= u7_sx[SUMW-1:DLO] + u7_sy[SUMW-1:DLO];
        {u8_y, u8_x, u8_i, u8_nv} <= {u7_y, u7_x, u7_i, u7_nv};
        u9_k <= u_key_next;
        {u9_y, u9_x} <= {u8_y, u8_x};
        u9_row <= u8_rw[ROWW-1:0];
        u9_lane <= (LANES == 1) ? {(LB > 0 ? LB : 1){1'b0}} : u8_i[LB > 0 ? LB-1 : 0:0];
        ub1 <= u_busy;
        if (rst) begin
            {u0_v, u1_v, u2_v, u3_v, u4_v, u5_v, u6_v, u7_v, u8_v, u9_v} <= 10'd0;
            t1 <= NEAR_NONE;
            t2 <= NEAR_NONE;
            ub1 <= 1'b0;
        end else begin
            u0_v <= u_issue;
            {u1_v, u2_v, u3_v, u4_v, u5_v, u6_v, u7_v, u8_v, u9_v} <= {u0_v, u1_v, u2_v, u3_v, u4_v, u5_v,
                                                                      u6_v, u7_v, u8_v};
            if (run_clear) begin
                t1 <= NEAR_NONE;
                t2 <= NEAR_NONE;
            end else if (u9_v) begin
                if (u_lt1) begin
                    t1 <= u9_k;
                    t2 <= t1;
                end else if (u_lt2) begin
                    t2 <= u9_k;
                end
            end
        end
    end
    wire [ROWW-1:0] u0_row = u0_rw[ROWW-1:0];

    // ---------------------------------------------------------------- the result and its hold
    // the final merge of the lanes' running pair with the unit's top two, full keys (the unit's nodes are
    // not in index order against the lanes'): comparisons and mux from registers in one cycle, so the
    // result is final a cycle after the running pair and a cycle after the unit's last update
    // (fm1, fm2, found2 and skip: declared with the row matches, which read them in the drain)
    wire          finish = (state == S_DRAIN) && (drain == 0) && !ub1;
    // a result waits for the hold, the late kills' check, and the root unit (the last root and its add)
    wire          wait_late = hold || (late_len != 5'd0) || rt_busy;
    // an early sweep's stale check at its finish (hmv registered from the lanes' pair, final a cycle
    // before): when nothing else holds the result, a stale late move in the lanes' pair replays at once
    // node i is one of the lanes' pair (a valid entry: a key's top bit set is none)
    function automatic in_pair(input [IW-1:0] i, input [IW-1:0] i1, input none1, input [IW-1:0] i2, input none2);
        in_pair = (i == i1 && !none1) || (i == i2 && !none2);
    endfunction
    reg  [UM-2:0] hmv_n;
    integer hn;
    always @* begin
        for (hn = 0; hn < UM - 1; hn = hn + 1)
            hmv_n[hn] = sw_early && hn < mv_len && in_pair(mv_idx[hn], run1[IW-1:0], run1[KN-1], run2[IW-1:0], run2[KN-1]);
    end
    wire          hw0_n = w0_r && in_pair(win_idx, run1[IW-1:0], run1[KN-1], run2[IW-1:0], run2[KN-1]);
    wire          mv_hit = (|hmv) || hw0;
    wire          mv_replay = finish && f_search && !replay && !wait_late && mv_hit;
    wire          hold_over = (state == S_HOLD) && held1 && !hold && !rt_busy;
    // the result is released: a first pass that need not wait, a replay, or the wait over and no late
    // kill among the winner and second
    wire          res_now = (finish && f_search && (replay || (!wait_late && !mv_hit))) || (hold_over && !hit_r);
    wire          replay_go = (hold_over && hit_r) || mv_replay;
    // the loop's next search sweep from a search's release itself (auto_ok: the sample there, no possible
    // lambda-th update, not the epoch's last, H < 2, so it shifts nothing): the release's cycle, with
    // everything else of the loop quiet (the hold over, the root unit free)
    wire          auto_go = res_now && auto_ok;
    wire          run_clear = ((state == S_IDLE || state == S_DONE) && start) || replay_go || auto_go;
    // the running result is cleared a cycle after the start (or the replay's go): no row reaches the
    // merge that early (SWEEP_PIPE), and merging neutral keys meanwhile changes nothing; so the start's
    // decode (an input from the core's state) does not feed the merge's comparison in the same cycle
    reg           run_clear_r;
    // the check in two register stages (each entry's match, then their OR), so S_HOLD lasts at least
    // two cycles: run1, run2 are final from the finish on, the late list's last push three cycles
    // before the hold can end
    reg [LM-1:0]  hm;
    reg           held1;
    integer lh;
    always @(posedge clk) begin
        held1 <= (state == S_HOLD);
        hit_r <= 1'b0;
        for (lh = 0; lh < LM; lh = lh + 1) begin
            hm[lh] <= late_idx[lh] == {{(MEB-IW){1'b0}}, fm1[IW-1:0]} ||
                      late_idx[lh] == {{(MEB-IW){1'b0}}, fm2[IW-1:0]};
            if (lh < late_len && found2 && hm[lh]) hit_r <= 1'b1;
        end
        // an early sweep's late moves (and a pre_go sweep's winner read unmasked in row 0) against the
        // lanes' own pair: a stale position there
        hmv <= hmv_n;
        hw0 <= hw0_n;
        if (mv_hit) hit_r <= 1'b1;
    end

    wire [KN-1:0] root1 = rc[0][2] ? ra1[0] : rb1[0];
    wire [KN-1:0] root2 = rc[0][2] ? (rc[0][1] ? ra2[0] : rb1[0]) : (rc[0][0] ? ra1[0] : rb2[0]);
    wire [KN-1:0] m1 = w11 ? run1 : root1;
    wire [KN-1:0] m2 = w11 ? (w21 ? run2 : root1) : (w12 ? run1 : root2);
    wire [KM-1:0] mm = wm ? run_max : (rmc[0] ? rma[0] : rmb[0]);
    // the run against the children being registered: m1 <= a1, b1, a2, b2 and m2 <= a1, b1
    wire          m1a1 = m1[KN-1:IW] <= ka1, m1b1 = m1[KN-1:IW] <= kb1;
    wire          m1a2 = m1[KN-1:IW] <= ka2, m1b2 = m1[KN-1:IW] <= kb2;
    wire          m2a1 = m2[KN-1:IW] <= ka1, m2b1 = m2[KN-1:IW] <= kb1;
    // the final merge with the unit's top two, from registers (comparisons and mux in one cycle)
    wire          f11 = run1 <= t1, f21 = run2 <= t1, f12 = run1 <= t2;
    always @(posedge clk) begin
        if (rst || run_clear_r) begin
            run1 <= NEAR_NONE;
            run2 <= NEAR_NONE;
            run_max <= MAX_NONE;
            {w11, w21, w12, wm} <= 4'b0000;
        end else begin
            run1 <= m1;
            run2 <= m2;
            run_max <= mm;
            w11 <= m1a1 && m1b1;
            w21 <= m2a1 && m2b1;
            w12 <= rc_next[2] ? (rc_next[1] ? m1a2 : m1b1) : (rc_next[0] ? m1a1 : m1b2);
            wm <= mm[KM-1:IW] >= om[1][KM-1:IW] && mm[KM-1:IW] >= om[2][KM-1:IW];
        end
        if (rst) begin
            fm1 <= NEAR_NONE;
            fm2 <= NEAR_NONE;
        end else begin
            fm1 <= f11 ? run1 : t1;
            fm2 <= f11 ? (f21 ? run2 : t1) : (f12 ? run1 : t2);
        end
    end

    // ---------------------------------------------------------------- square root of the winner
    wire          sqrt_start = res_now && found2;
    wire          sqrt_done;
    wire [SW-1:0] sqrt_root;
    gng_isqrt #(.IN_BITS(DW), .PER_CYCLE(`GNG_SQRT_BITS_PER_CYCLE)) u_sqrt (
        .clk(clk), .rst(rst), .start(sqrt_start), .value(win_d2),
        .done(sqrt_done), .root(sqrt_root)
    );
    // floor(root * H / 2**GF) from two 16-bit halves of the search's H (one DSP48E1 each): u = hi +
    // (lo >> 16) in two carry chains, the value u >> (GF - 16) (the dropped low bits of lo cannot carry)
    (* keep *) reg [SW-1:0] root_r;                      // keep: the registers around the multipliers
    (* keep *) reg [GB-1:0] g_cap;                       //   stay in the fabric (see the lane note)
    (* keep *) reg [SW+GB/2-1:0] rm_hi;
    /* verilator lint_off UNUSEDSIGNAL */  // bits floored away (rm_lo's low 16 cannot carry into the value)
    (* keep *) reg [SW+GB/2-1:0] rm_lo;
    reg [17:0]    ru_lo;
    /* verilator lint_on UNUSEDSIGNAL */
    reg           ru_c;
    /* verilator lint_off UNUSEDSIGNAL */  // root * H < 2**(SW + 2 + GF): u's top bit is 0
    wire [SW+GB/2-18:0] ru_hi = {1'b0, rm_hi[SW+GB/2-1:18]} + {{(SW+GB/2-17-3){1'b0}}, rm_lo[SW+GB/2-1:34]}
                                + {{(SW+GB/2-18){1'b0}}, ru_c};
    /* verilator lint_on UNUSEDSIGNAL */
    wire [PW-1:0] root_h = {ru_hi[PW+GF-35:0], ru_lo[17:GF-16]};
    /* verilator lint_off UNUSEDSIGNAL */  // gh * INV_DECAY < 2**(2 GF + 2): the sum's top bits are 0
    wire [GB/2+8-1:0] gt_hi = gm[GB+GB/2-1:GB/2+8] + {16'd0, gl[GB-1:GB/2+8]} + {{(GB/2+7){1'b0}}, gt_c};
    /* verilator lint_on UNUSEDSIGNAL */
    // the values a sweep applies, shifted by each slot's renormalisations; two adds of one node summed in slot 0
    wire [PW-1:0] pv0 = (pa_nd[0] == 2'd0) ? pa_val[0] : (pa_nd[0] == 2'd1) ? pa_val[0] >> 1 : pa_val[0] >> 2;
    wire [PW-1:0] pv1 = (pa_nd[1] == 2'd0) ? pa_val[1] : (pa_nd[1] == 2'd1) ? pa_val[1] >> 1 : pa_val[1] >> 2;
    // a sweep's start: the slots it applies (all for a plain sweep, those a search start saw before)
    wire [1:0]    app_next = cmd[`GNG_CMD_SEARCH_BIT] ? pa_seen : pa_v;
    wire          rwait_next = (app_next & ~pa_rdy) != 2'b00;  // an add it applies is not in yet: S_RWAIT
    // an auto start (auto_go) reads its first row in the release's own cycle (the drain reads row 0) when
    // the release is a finish's (not the hold's: the late kills become the list there), it need not wait
    // and it has two rows (so the start still goes to S_SWEEP: one next-state more would make the state's
    // decode, from the write-back's output stall through its READ start, an 11-cell path), or after
    // pre_go (three rows at least; the release's read is then row 1). From three rows on pre_go takes the
    // auto starts whose release is known a cycle ahead; since the adjacency's updates are as long as their
    // tasks the others (the hold ending in the release's very cycle) came in none of the benches' epochs
    // nor `bench accel`'s, so they read row 0 after the release as any other start
    wire          row0_go = auto_go && finish && !rwait_next && (lr32 == 32'd1 || pre_r);
    // ... or a cycle sooner (pre_go): the finish comes next cycle (the drain's last count, or the fix-up
    // unit's last cycle: the unit idle now) with a release nothing can hold (a replay's finish, or a first
    // pass with nothing waiting now: the hold, once low, stays low until the next strobe, no late kill
    // comes after it, the root unit only frees), and the next sweep is an auto start (auto_ok holds to the
    // release) with its adds in and three rows at least: its row 0 is read now, unmasked (the winner is not
    // final yet: a stale winner there replays, w0_r), row 1 with the release (rd_cur), row 0's stage A
    // on the offered sample (smp_n) and its stage B without a shift. Only the finish's stale check (a
    // late move in the lanes' pair, final too late for this cycle's decision) can still turn the release
    // into a replay: row 0 is then dropped before its stage B (pre_cancel), having written nothing
    wire          fin_next = drn && !u_busy && (drain == 5'd1 || (drain == 5'd0 && ub1));
    wire          pre_go = fin_next && f_search && (replay || !wait_late) && auto_ok &&
                           ((pa_seen & ~pa_rdy) == 2'b00) && lr32 > 1;
    wire          pre_cancel = pre_r && !auto_go;  // a stale late move replays instead: row 0 dropped
    // (pre_r comes with the drain: the row of the winner being released, fm1's, is win_row_w's there)
    wire          fm1_row0 = (win_row_w[ROWW-1:0] == 0);
    // an auto start's next row to read: 2 after pre_go, 1 after row0_go
    /* verilator lint_off UNUSEDSIGNAL */
    wire [31:0]   rd_auto = pre_r ? 32'd2 : row0_go ? 32'd1 : 32'd0;
    /* verilator lint_on UNUSEDSIGNAL */
    wire          new_slot = pa_v[0];                   // the slot a new add takes (one is free then)

    // ---------------------------------------------------------------- sequencing
    integer p, ps, q;  // q: a list entry, written by the mark word's entry p when q = len + p (a compare
                       // with a constant per (q, p), not an address adder then its decode: the 10-cell bound)
    wire [4:0] mark_count = {3'b000, mark_word[`GNG_MARK_COUNT_LSB +: 2]};
    always @(posedge clk) begin
        nm1_r <= n_active - 1'b1;
        nz_r <= (n_active != 0);
        big_r <= (n_active > N_MAX[`GNG_N_ACTIVE_BITS-1:0]);
        lane_r <= node_lane;
        run_clear_r <= run_clear;
        xv0 <= {1'b0, pv0} + (same_r ? {1'b0, pv1} : {AW_{1'b0}});
        xv1 <= {1'b0, pv1};
        shr <= dsh && !replay && !pre_r;  // (pre_go's row 0 reaches stage B before the start clears dsh)
        smp_n_x <= cmd[`GNG_CMD_X_LSB +: `GNG_SAMPLE_BITS];
        smp_n_y <= cmd[`GNG_CMD_Y_LSB +: `GNG_SAMPLE_BITS];
        rm_hi <= root_r * g_cap[GB-1:GB/2];
        rm_lo <= root_r * g_cap[GB/2-1:0];
        gm <= gh * gi;
        done <= 1'b0;
        res_ready <= 1'b0;
        res_auto <= 1'b0;
        if (rst) begin
            state <= S_IDLE;
            cmd_r <= 32'd0;
            rd_row <= 0;
            last_row <= 0;
            drain <= 5'd0;
            s1_valid <= 1'b0;
            a_valid <= 1'b0;
            b_valid <= 1'b0;
            c_valid <= 1'b0;
            u_wp <= 1'b0;
            u_mvj <= 5'd0;
            sw_early <= 1'b0;
            w0_r <= 1'b0;
            pre_r <= 1'b0;
            ucnt <= 0;
            u_gate <= 0;
            mv_len <= 5'd0;
            s1_row <= 0;
            prev_x <= 0;
            prev_y <= 0;
            win_pend <= 1'b0;
            win_idx <= 0;
            root_r <= 0;
            gain <= GAIN_ONE;
            gc <= 3'd0;
            dsh <= 1'b0;
            lane_r <= 0;
            run_clear_r <= 1'b0;
            list_len <= 5'd0;
            late_len <= 5'd0;
            replay <= 1'b0;
            pa_v <= 2'b00;
            pa_old <= 2'b00;
            pa_rdy <= 2'b00;
            app <= 2'b00;
            same_r <= 1'b0;
            rt_st <= 2'd0;
            rt_wait <= 5'd0;
            step_nx <= 1'b0;
            rt_has <= 1'b0;
            rt_slot <= 1'b0;
            res_win <= 32'd0;
            res_upd <= 1'b0;
            res_max <= 32'd0;
            res_maxerr <= 0;
            dsum <= 0;
            dcarry <= 1'b0;
            res_x <= 0;
            res_y <= 0;
            res_err <= 0;
            res_valid <= 1'b0;
        end else begin
            s1_valid <= (state == S_SWEEP) || row0_go || pre_go;
            pre_r <= pre_go;
            s1_row <= rd_cur;
            a_valid <= s1_valid && !pre_cancel;
            a_row <= s1_row;
            b_valid <= a_valid;
            b_row <= a_row;
            c_valid <= b_valid;
            c_row <= b_row;
            if (u_issue) begin  // the fix-up unit issues its next node (u0): the winner, then the moves
                if (u_wp) u_wp <= 1'b0;
                else u_mvj <= u_mvj + 5'd1;
            end
            if ((state == S_SWEEP || state == S_DRAIN) && ucnt != u_gate) ucnt <= ucnt + 1'b1;
            if (mark_push && mark_late && mark_kill) begin  // a late kill: kept apart until the result
                /* verilator lint_off WIDTHEXPAND */
                for (q = 0; q < LM; q = q + 1)
                    for (p = 0; p < `GNG_MARKS_PER_WORD; p = p + 1)
                        if (p < mark_count && q >= p && late_len == q - p) late_idx[q] <= mark_word[p*MEB +: MEB];
                /* verilator lint_on WIDTHEXPAND */
                late_len <= (late_len + mark_count > LM) ? LM[4:0] : late_len + mark_count;
            end else if (mark_push && !mark_late && (state == S_IDLE || state == S_DONE)) begin  // the next sweep's list
                /* verilator lint_off WIDTHEXPAND */
                for (q = 0; q < LM; q = q + 1) begin
                    for (p = 0; p < `GNG_MARKS_PER_WORD; p = p + 1) begin
                        if (p < mark_count && q >= p && list_len == q - p) begin
                            list_idx[q] <= mark_word[p*MEB +: MEB];
                            list_k[q] <= mark_kill;
                        end
                    end
                end
                /* verilator lint_on WIDTHEXPAND */
                list_len <= (list_len + mark_count > LM) ? LM[4:0] : list_len + mark_count;
            end
            // the moves, for the fix-up unit (at most DEG_MAX: the winner's row): a late one is the unit's
            // alone (the lanes do not mask it), one for the next sweep is in its list too
            if (mark_push && !mark_kill && (mark_late || state == S_IDLE || state == S_DONE)) begin
                /* verilator lint_off WIDTHEXPAND */
                for (q = 0; q < UM - 1; q = q + 1)
                    for (p = 0; p < `GNG_MARKS_PER_WORD; p = p + 1)
                        if (p < mark_count && q >= p && mv_len == q - p) mv_idx[q] <= mark_word[p*MEB +: IW];
                /* verilator lint_on WIDTHEXPAND */
                mv_len <= (mv_len + mark_count > UM - 1) ? UM[4:0] - 5'd1 : mv_len + mark_count;
            end
            // the root unit: root, then the distance sum's halves beside root * H (the products, the low
            // carry chain, the high one into the slot)
            case (rt_st)
                2'd0: if (sqrt_done) begin
                    root_r <= sqrt_root;
                    rt_st <= 2'd1;
                end
                2'd1: begin
                    {dcarry, dsum[DSH-1:0]} <= {1'b0, dsum[DSH-1:0]} + {{(DSH+1-SW){1'b0}}, root_r};
                    rt_st <= 2'd2;
                end
                2'd2: begin
                    dsum[`GNG_DSUM_BITS-1:DSH] <= dsum[`GNG_DSUM_BITS-1:DSH] + {{(`GNG_DSUM_BITS-DSH-1){1'b0}}, dcarry};
                    {ru_c, ru_lo} <= {1'b0, rm_hi[17:0]} + {1'b0, rm_lo[33:16]};
                    rt_st <= 2'd3;
                end
                default: begin
                    for (ps = 0; ps < 2; ps = ps + 1) begin  // constant indices (a variable one is an adder)
                        if (rt_has && rt_slot == ps[0]) begin
                            pa_val[ps] <= root_h;
                        end
                    end
                    rt_st <= 2'd0;
                end
            endcase
            // the root unit's wait, in working cycles: its value is in by then (the unit runs in real time)
            if (tick && rt_wait != 5'd0) begin
                rt_wait <= rt_wait - 5'd1;
                for (ps = 0; ps < 2; ps = ps + 1)
                    if (rt_wait == 5'd1 && rt_has && rt_slot == ps[0]) pa_rdy[ps] <= 1'b1;
            end
            // the gain step after a decay sweep's start (gh set there): products, low sum, H
            if (gc != 3'd0) gc <= (gc == 3'd4) ? 3'd0 : gc + 3'd1;
            if (gc == 3'd1) gi <= inv_decay[GB-1:GB/2];
            if (gc == 3'd2) gl <= gm[GB+GB/2-1:GB/2];
            if (gc == 3'd3) {gt_c, gt_lo} <= {1'b0, gm[GB/2+7:0]} + {1'b0, gl[GB/2+7:0]};
            if (gc == 3'd4) gain <= {gt_hi[GB/2+5:0], gt_lo[GB/2+7:GF-16]};
            case (state)
                S_IDLE, S_DONE: if (start) begin  // S_DONE: an early start at its result strobe
                    done <= (state == S_DONE);
                    cmd_r <= cmd;
                    rd_row <= 0;
                    last_row <= last_row_next;
                    case (cmd[`GNG_CMD_OP_LSB +: `GNG_CMD_OP_BITS])
                        `GNG_OP_SWEEP: begin
                            // the fix-up unit's nodes: the list's moves, then the pending winner
                            u_wp <= win_pend;
                            u_mvj <= 5'd0;
                            sw_early <= mark_late;
                            w0_r <= 1'b0;
                            ucnt <= 0;
                            u_gate <= gate32[UCW-1:0];
                            // the pending adds: the applied ones leave (their values stay for the
                            // sweep), every one counts this sweep's renormalisation, a search start
                            // marks them seen. A decay step: H halved if 2 or more (the lanes shift),
                            // then times INV_DECAY (gc)
                            app <= app_next;
                            same_r <= (&app_next) && pa_idx[0] == pa_idx[1];
                            pa_v <= pa_v & ~app_next;
                            if (cmd[`GNG_CMD_SEARCH_BIT]) pa_old <= pa_v;
                            dsh <= cmd[`GNG_CMD_DECAY_BIT] && gain[GB-1];
                            if (cmd[`GNG_CMD_DECAY_BIT]) begin
                                gh <= gain[GB-1] ? {1'b0, gain[GB-1:1]} : gain;
                                gi <= inv_decay[GB/2-1:0];
                                gc <= 3'd1;
                                if (pa_v[0] && gain[GB-1]) pa_nd[0] <= pa_nd[0] + 2'd1;
                                if (pa_v[1] && gain[GB-1]) pa_nd[1] <= pa_nd[1] + 2'd1;
                            end
                            state <= ((app_next & ~pa_rdy) != 2'b00) ? S_RWAIT : S_SWEEP;
                        end
                        `GNG_OP_WRITE, `GNG_OP_READ: state <= S_NODE1;
                        `GNG_OP_CLEAR: state <= S_CLEAR;
                        default: state <= S_DONE;
                    endcase
                end else if (state == S_DONE) begin
                    done <= 1'b1;
                    state <= S_IDLE;
                end
                S_RWAIT: begin  // an applied add's root is not in yet: the sweep starts when it is
                    if ((app & ~pa_rdy) == 2'b00) state <= S_SWEEP;
                end
                S_SWEEP: begin
                    rd_row <= rd_row + 1'b1;
                    if (rd_row == last_row) begin
                        rd_row <= 0;  // the drain reads row 0 (row0_go)
                        state <= S_DRAIN;
                        drain <= DRAIN_CYCLES[4:0];
                    end
                end
                S_DRAIN: begin
                    // the next search sweep's adds, for row 0 read here (the last row's stage A is past)
                    app <= pa_seen;
                    same_r <= (&pa_seen) && pa_idx[0] == pa_idx[1];
                    if (drain != 5'd0) begin
                        drain <= drain - 5'd1;
                    end else if (!ub1) begin  // the fix-up unit's top two final a cycle before
                        if (!replay) begin
                            res_max <= run_max[KM-1] ? {1'b1, {(31-IW){1'b0}}, ~run_max[IW-1:0]} : 32'd0;
                            res_maxerr <= run_max[KM-1] ? run_max[IW +: EW] : {EW{1'b0}};
                        end
                        list_len <= 5'd0;
                        win_pend <= 1'b0;
                        app <= 2'b00;
                        replay <= 1'b0;
                        state <= (f_search && !replay && wait_late) ? S_HOLD : S_DONE;
                        if (!(f_search && !replay && wait_late)) begin  // the moves checked (S_HOLD: there)
                            mv_len <= 5'd0;
                            sw_early <= 1'b0;
                            w0_r <= 1'b0;
                        end
                        if (mv_replay) begin  // a stale late move won: the replay pass at once
                            replay <= 1'b1;
                            rd_row <= 0;
                            state <= S_SWEEP;
                        end
                    end
                end
                S_HOLD: if (hold_over) begin  // the late kills become the list: applied by a replay or the next sweep
                    for (p = 0; p < LM; p = p + 1) begin
                        list_idx[p] <= late_idx[p];
                        list_k[p] <= 1'b1;
                    end
                    list_len <= late_len;
                    late_len <= 5'd0;
                    mv_len <= 5'd0;
                    sw_early <= 1'b0;
                    w0_r <= 1'b0;
                    if (hit_r) begin
                        replay <= 1'b1;
                        rd_row <= 0;
                        state <= S_SWEEP;
                    end else begin
                        state <= S_DONE;
                    end
                end
                S_NODE1: state <= S_NODE2;
                S_NODE2: begin
                    if (op == `GNG_OP_READ) begin
                        res_x <= sel_c[CW-1:0];
                        res_y <= sel_c[2*CW-1:CW];
                        res_err <= sel_e;
                        res_valid <= sel_v;
                    end
                    state <= S_DONE;
                end
                S_CLEAR: begin
                    rd_row <= rd_row + 1'b1;
                    if (rd_row == ROWS[CNTW-1:0] - 1'b1) state <= S_DONE;
                    list_len <= 5'd0;
                    mv_len <= 5'd0;
                    w0_r <= 1'b0;
                    late_len <= 5'd0;
                    win_pend <= 1'b0;
                    pa_v <= 2'b00;
                    gain <= GAIN_ONE;
                    dsum <= 0;
                    prev_x <= 0;
                    prev_y <= 0;
                end
                default: state <= S_IDLE;
            endcase
            // the next search sweep from the release (auto_go): as a start, with the released winner as its
            // pending one, no shift (H < 2) and its decay step a cycle later (step_nx: the result's update)
            step_nx <= auto_go && found2 && !skip;
            if (step_nx) begin
                gh <= gain;
                gi <= inv_decay[GB/2-1:0];
                gc <= 3'd1;
            end
            if (auto_go) begin
                cmd_r <= cmd;
                rd_row <= rd_auto[CNTW-1:0];
                last_row <= last_row_next;
                u_wp <= found2 && !skip;
                u_mvj <= 5'd0;
                sw_early <= 1'b1;
                w0_r <= pre_r && found2 && !skip && fm1_row0;
                ucnt <= 0;
                u_gate <= gate32[UCW-1:0];
                app <= app_next;
                same_r <= (&app_next) && pa_idx[0] == pa_idx[1];
                pa_v <= pa_v & ~app_next;
                pa_old <= pa_v;
                dsh <= 1'b0;
                state <= rwait_next ? S_RWAIT : S_SWEEP;
            end
            // a released result: the pending winner's move for the next sweep, its root and error add
            if (res_now) begin
                res_auto <= auto_go;
                res_ready <= 1'b1;
                g_cap <= gain;
                rt_wait <= found2 ? RT_WAIT : 5'd0;
                res_win <= found2 ? {1'b1, {(`GNG_INDEX_BITS-IW){1'b0}}, fm2[IW-1:0],
                                     skip, {(`GNG_INDEX_BITS-IW){1'b0}}, fm1[IW-1:0]} : 32'd0;
                res_upd <= found2 && !skip && fm1[IW-1:0] != fm2[IW-1:0];
                rt_has <= found2 && !skip;
                rt_slot <= new_slot;
                if (found2 && !skip) begin
                    win_pend <= 1'b1;
                    win_idx <= fm1[IW-1:0];
                    prev_x <= smp_x;
                    prev_y <= smp_y;
                    for (ps = 0; ps < 2; ps = ps + 1) begin
                        if (new_slot == ps[0]) begin
                            pa_v[ps] <= 1'b1;
                            pa_old[ps] <= auto_go;  // seen by the sweep started with it
                            pa_rdy[ps] <= 1'b0;
                            pa_nd[ps] <= 2'd0;
                            pa_idx[ps] <= fm1[IW-1:0];
                        end
                    end
                end
            end
        end
    end
endmodule

`default_nettype wire
